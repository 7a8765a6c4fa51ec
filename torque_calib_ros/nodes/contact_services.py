"""The estimator's services ~/zero and ~/identify_payload (std_srvs/Trigger)."""
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from torque_calib_ros.core.contact.payload import identify_payload, static_wrenches
from torque_calib_ros.core.contact.still_periods import MIN_WINDOW_SAMPLES
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds


class Refusal(Exception):
    """A service request that cannot be served now; the text says why."""


class ContactServices:
    """
    Zero the gauges at rest; identify the payload from the recent still poses (and apply it).

    ContactOutput sets `node`, `p` (its parameters), `pairing`, `periods` (StillPeriods),
    `rest` (RestCheck) and `payload`, and from the robot model on `estimator`, `zero`
    (GaugeZero) and `monitor` (the node's FaultMonitor; None before).
    """

    def _create_services(self, node):
        node.create_service(Trigger, '~/zero', self._serve(self._zero))
        node.create_service(Trigger, '~/identify_payload', self._serve(self._identify))

    def _serve(self, handler):
        def serve(request, response):
            try:
                response.message = handler()
                response.success = True
            except Refusal as e:
                response.success, response.message = False, f'refused: {e}'
            self.node.get_logger().info(response.message)
            return response
        return serve

    def _check_at_rest(self, what):
        if self.estimator is None:
            raise Refusal('no robot model yet (waiting for robot_description)')
        last = self.periods.last_sample
        if last is None:
            raise Refusal('no paired joint state and gauge sample received yet')
        age = clock_seconds(self.node.get_clock()) - last
        if age > self.pairing.stale_timeout:
            raise Refusal(f'the inputs are stale: the last paired sample is {age:.3f} s old '
                          f'(stale_timeout {self.pairing.stale_timeout:g} s)')
        still = self.periods.still
        if still.still_since is None:
            raise Refusal(f'the arm is moving ({still.speed:.3g} rad/s, still_velocity '
                          f'{still.still_velocity:g}): {what}')

    def _zero(self):
        self._check_at_rest('hold it still without contact and call again')
        window = self.periods.recent()
        window_s = self.p['zero_window']
        if window is None:
            still_for = self.periods.still_for(clock_seconds(self.node.get_clock()))
            raise Refusal(f'the arm has been still for only {still_for:.2f} s; zero_window '
                          f'is {window_s:g} s: call again when it has been still that long')
        if window.count < MIN_WINDOW_SAMPLES:
            raise Refusal(f'only {window.count} paired samples in the last {window_s:g} s '
                          f'(at least {MIN_WINDOW_SAMPLES} needed)')
        try:
            self.zero.zero(window.positions, window.readings, self.payload)
        except InputError as e:
            raise Refusal(str(e)) from None
        self.rest.restart()
        # What the monitor excluded, summed and learnt was judged on the old biases.
        self.monitor.rebase()
        return (f'zeroed on {window.count} samples over {window.end - window.start:.2f} s at '
                f'rest, payload {self.payload.mass:g} kg modelled; offsets from the '
                f'calibration [gauge units]: {self.zero.text()}; fault monitor re-based')

    def _identify(self):
        self._check_at_rest('call it at rest, after the last still pose')
        if self.estimator.force_only:
            raise Refusal('force_only estimates no moment, so the centre of mass cannot be '
                          'identified: restart without force_only')
        try:
            fit = identify_payload(*static_wrenches(self.estimator,
                                                    self.periods.recent_periods()))
        except InputError as e:
            raise Refusal(str(e)) from None
        text = fit.text()
        if not self.p['apply_identified_payload']:
            return text + '; not applied (apply_identified_payload is false)'
        results = self.node.set_parameters([
            Parameter('payload_mass', value=fit.mass),
            Parameter('payload_com', value=[float(c) for c in fit.com])])
        refused = [r.reason for r in results if not r.successful]
        if refused:
            return text + '; not applied: ' + '; '.join(refused)
        return text + '; applied to payload_mass and payload_com'
