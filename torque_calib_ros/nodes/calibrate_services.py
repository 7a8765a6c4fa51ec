"""The calibrate node's services ~/capture, ~/compute, ~/reset, ~/drop_last (Trigger)."""
from std_srvs.srv import Trigger

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.calibration.progress import summary
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.files.journal import DROPPED_SUFFIX
from torque_calib_ros.core.files.report import report_path, write_report
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds


class CalibrateServices:
    """
    Capture a sample now, fit and write the calibration, start over, drop the last sample.

    The node sets `p` (its parameters), `capture` (AutoCapture), `journal`
    (CalibrationJournal, None until the robot model is known), `progress`, `robot` and
    `layout`, and defines `_record(sample)`, which journals one sample and returns its line.
    """

    def _create_services(self):
        for name, callback in (('~/capture', self._on_capture), ('~/compute', self._on_compute),
                               ('~/reset', self._on_reset),
                               ('~/drop_last', self._on_drop_last)):
            self.create_service(Trigger, name, callback)

    def _not_started(self, response):
        response.success = False
        response.message = 'no robot model yet (waiting for robot_description)'
        return response

    def _on_capture(self, request, response):
        if self.journal is None:
            return self._not_started(response)
        now = clock_seconds(self.get_clock())
        sample = self.capture.capture_now(now)
        if sample is None:
            response.success = False
            response.message = (f'no paired gauge and joint samples in the last '
                                f'{self.p["average_window"]:g} s')
            return response
        response.success = True
        response.message = self._record(sample)
        if sample.speed > self.p['still_velocity']:
            response.message += (f'; warning: joints were moving (up to {sample.speed:.3g} '
                                 'rad/s) during the averaging window')
        return response

    def _on_compute(self, request, response):
        if self.journal is None:
            return self._not_started(response)
        samples = self.journal.read()
        if len(samples) < self.p['min_samples']:
            response.success = False
            response.message = (f'only {len(samples)} samples; min_samples is '
                                f'{self.p["min_samples"]}')
            return response
        try:
            cal = fit_calibration(self.robot, self.layout, samples, model=self.p['model'],
                                  link_inertia=self.p['link_inertia'],
                                  mass_prior=self.p['mass_prior'], com_prior=self.p['com_prior'])
            write_calibration(self.p['output_file'], cal)
        except InputError as e:
            response.success = False
            response.message = f'refused: {e}'
        except OSError as e:
            response.success = False
            response.message = f'cannot write {self.p["output_file"]}: {e.strerror}'
        else:
            response.success = True
            response.message = summary(cal, self.p['output_file'])
            if self.p['write_report']:
                response.message += '\n' + self._report(cal, samples)
        self.get_logger().info(response.message)
        return response

    def _report(self, cal, samples):
        path = report_path(self.p['output_file'])
        try:
            write_report(path, self.robot, cal, samples)
        except (OSError, InputError) as e:
            return f'report not written: {path}: {getattr(e, "strerror", None) or e}'
        return f'report written to {path}'

    def _on_reset(self, request, response):
        if self.journal is None:
            return self._not_started(response)
        try:
            kept = self.journal.start_over()
        except OSError as e:
            response.success = False
            response.message = f'cannot rename journal {self.journal.path}: {e.strerror}'
            return response
        self.progress.clear()
        self.capture.load_changed(clock_seconds(self.get_clock()))
        response.success = True
        response.message = (f'started over: the old journal is kept as {kept}' if kept
                            else 'started over (the journal was empty)')
        self.get_logger().info(response.message)
        return response

    def _on_drop_last(self, request, response):
        if self.journal is None:
            return self._not_started(response)
        try:
            dropped = self.journal.drop_last()
        except OSError as e:
            response.success = False
            response.message = f'cannot rewrite journal {self.journal.path}: {e.strerror}'
            return response
        response.success = dropped is not None
        if dropped is None:
            response.message = 'nothing to drop: the journal has no sample'
            return response
        self.progress.reload(self.journal.rows())
        response.message = (f'dropped the last sample (load {dropped[0]:.3g} kg), kept in '
                            f'{self.journal.path}{DROPPED_SUFFIX}; {dropped[1]} samples left')
        self.get_logger().info(response.message)
        return response
