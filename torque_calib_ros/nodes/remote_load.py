"""
Telling the calibrate node which weight hangs on the arm, as an operator would.

The sim's calibration routine pauses at each load change until the calibrate node has
accepted load_mass and load_com, set together through its set_parameters_atomically
service so that a sample never records half a change. Requests that go unanswered are
given up and sent again: the calibrate node may have died mid-request and come back.
"""
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter

from torque_calib_ros.nodes.plumbing.stamps import clock_seconds

# Seconds between "waiting for the calibrate node" log lines, and before asking it again
# after a refusal.
WAIT_LOG_PERIOD = 5.0
# Seconds between checks whether the calibrate node's parameter service is up.
RETRY_PERIOD = 0.1
# A load request unanswered this long is given up and asked again [s].
LOAD_REQUEST_TIMEOUT = 2.0


class RemoteLoad:
    """Sets a node's load parameters; `confirmed(load, now)` runs once it has accepted them."""

    def __init__(self, node, target, confirmed):
        self.node = node
        self.confirmed = confirmed
        self.client = None
        if target:
            self.client = node.create_client(
                SetParametersAtomically, target.rstrip('/') + '/set_parameters_atomically')
        self._request = None
        self._request_time = 0.0
        self._next_attempt = 0.0

    def forget(self):
        """Drop the request in flight, if any: a new routine no longer wants it."""
        self._request = None

    def tell(self, load, now):
        """Ask for `load` (again, when due); polled while the routine waits for it."""
        if self.client is None:
            self.confirmed(load, now)
            return
        log = self.node.get_logger()
        if self._request is not None and now - self._request_time > LOAD_REQUEST_TIMEOUT:
            log.warning(f'{self.client.srv_name} did not answer in {LOAD_REQUEST_TIMEOUT:g} s; '
                        'asking again')
            self.client.remove_pending_request(self._request)
            self._request = None
        if self._request is not None or now < self._next_attempt:
            return
        if not self.client.service_is_ready():
            self._next_attempt = now + RETRY_PERIOD
            log.info(f'waiting for {self.client.srv_name} to set the calibration load',
                     throttle_duration_sec=WAIT_LOG_PERIOD)
            return
        request = SetParametersAtomically.Request(parameters=[
            Parameter('load_mass', value=float(load.mass)).to_parameter_msg(),
            Parameter('load_com', value=[float(c) for c in load.com]).to_parameter_msg()])
        self._request = self.client.call_async(request)
        self._request_time = now
        self._request.add_done_callback(lambda future: self._answered(future, load))

    def _answered(self, future, load):
        if future is self._request:
            self._request = None
        result = future.result().result
        now = clock_seconds(self.node.get_clock())
        if not result.successful:
            self._next_attempt = now + WAIT_LOG_PERIOD
            self.node.get_logger().error(f'{self.client.srv_name} refused load {load.mass:g} kg '
                                         f'at {list(load.com)}: {result.reason}')
            return
        self.node.get_logger().info(f'calibration load {load.mass:g} kg at {list(load.com)} m')
        self.confirmed(load, now)
