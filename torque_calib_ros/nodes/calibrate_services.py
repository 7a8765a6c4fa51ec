"""
The calibrate node's services (std_srvs/Trigger), the static fit's and the dynamics'.

~/capture, ~/compute, ~/reset and ~/drop_last for the static samples; ~/record_excitation
and ~/identify_dynamics for the arm's dynamics from a run of it moving.
"""
from std_srvs.srv import Trigger

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.calibration.progress import summary
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.pairing import JointSample
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.files.journal import beside_output, DROPPED_SUFFIX
from torque_calib_ros.core.files.report import report_path, write_report
from torque_calib_ros.core.files.run_recording import (DYNAMICS_SUFFIX, identify_recording,
                                                       RUN_SUFFIX, RunRecorder)
from torque_calib_ros.core.files.samples import read_samples
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds


class CalibrateServices:
    """
    Capture a sample now, fit and write the calibration, start over, drop the last sample.

    The node sets `p` (its parameters), `capture` (AutoCapture), `journal`
    (CalibrationJournal, None until the robot model is known), `progress`, `robot` and
    `layout`, and defines `_record(sample)`, which journals one sample and returns its line.
    """

    recorder = None         # RunRecorder while ~/record_excitation records
    recording_since = None

    def _create_services(self):
        for name, callback in (('~/capture', self._on_capture), ('~/compute', self._on_compute),
                               ('~/reset', self._on_reset),
                               ('~/drop_last', self._on_drop_last),
                               ('~/record_excitation', self._on_record_excitation),
                               ('~/identify_dynamics', self._on_identify_dynamics)):
            self.create_service(Trigger, name, callback)

    def _joint_sample(self, stamp, arrival, positions, velocities):
        # With the velocities: a recorded run keeps what the driver measured.
        return JointSample(stamp, arrival, positions, velocities)

    def _record_moving(self, joint, readings, stamp, arrival):
        """Add one paired gauge sample to the run being recorded (its instant's joints)."""
        if arrival - self.recording_since > self.p['max_excitation_time']:
            self.get_logger().warning(f'~/record_excitation: stopped after '
                                      f'{self.p["max_excitation_time"]:g} s '
                                      f'(max_excitation_time): {self.recorder.rows} rows in '
                                      f'{self.recorder.path}')
            self.recorder.close()
            self.recording_since = None
            return
        joint, _ = self.pairing.joint_at(stamp, joint)
        self.recorder.add(joint.stamp if stamp is None else stamp, joint.positions,
                          joint.velocities, readings)

    def _on_record_excitation(self, request, response):
        if self.journal is None:
            return self._not_started(response)
        if self.recorder is not None:
            self.recorder.close()
        path = self.p['excitation_file'] or beside_output(self.p['output_file'], RUN_SUFFIX)
        self.recorder = RunRecorder(path, self.robot.joint_names, self.layout.names)
        self.recording_since = clock_seconds(self.get_clock())
        response.success = True
        response.message = (f'recording the arm moving into {path}: play the excitation '
                            '(plan --excitation) with nothing touching the tool, then call '
                            '~/identify_dynamics')
        self.get_logger().info(response.message)
        return response

    def _on_identify_dynamics(self, request, response):
        if self.journal is None:
            return self._not_started(response)
        recorder, self.recorder, self.recording_since = self.recorder, None, None
        if recorder is None or not recorder.rows:
            return self._refuse(response, 'nothing recorded: call ~/record_excitation, move '
                                'the arm, then call ~/identify_dynamics')
        recorder.close()
        out = self.p['dynamics_output_file'] or beside_output(self.p['output_file'],
                                                              DYNAMICS_SUFFIX)
        try:
            cal = read_calibration(self.p['output_file'])
            cal.check_robot(self.robot)
            samples = read_samples(recorder.path, self.robot.joint_names, cal.sensor_names,
                                   loads=False)
            result, _ = identify_recording(self.robot, cal, samples, recorder.path)
            write_calibration(out, result.calibration)
        except InputError as e:
            self._refuse(response, f'refused: {e}')
        except OSError as e:
            self._refuse(response, f'cannot read or write: {e.filename}: {e.strerror}')
        else:
            response.success = True
            response.message = '\n'.join([f'{recorder.rows} rows from {recorder.path}']
                                         + result.lines + [f'wrote {out}'])
        self.get_logger().info(response.message)
        return response

    @staticmethod
    def _refuse(response, message):
        """Answer a call with a failure saying why."""
        response.success = False
        response.message = message
        return response

    def _not_started(self, response):
        return self._refuse(response, 'no robot model yet (waiting for robot_description)')

    def _on_capture(self, request, response):
        if self.journal is None:
            return self._not_started(response)
        now = clock_seconds(self.get_clock())
        sample = self.capture.capture_now(now)
        if sample is None:
            return self._refuse(response, 'no paired gauge and joint samples in the last '
                                f'{self.p["average_window"]:g} s')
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
            return self._refuse(response, f'only {len(samples)} samples; min_samples is '
                                f'{self.p["min_samples"]}')
        try:
            cal = fit_calibration(self.robot, self.layout, samples, model=self.p['model'],
                                  link_inertia=self.p['link_inertia'],
                                  mass_prior=self.p['mass_prior'], com_prior=self.p['com_prior'])
            write_calibration(self.p['output_file'], cal)
        except InputError as e:
            self._refuse(response, f'refused: {e}')
        except OSError as e:
            self._refuse(response, f'cannot write {self.p["output_file"]}: {e.strerror}')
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
            return self._refuse(response, f'cannot rename journal {self.journal.path}: '
                                f'{e.strerror}')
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
            return self._refuse(response, f'cannot rewrite journal {self.journal.path}: '
                                f'{e.strerror}')
        response.success = dropped is not None
        if dropped is None:
            response.message = 'nothing to drop: the journal has no sample'
            return response
        self.progress.reload(self.journal.rows())
        response.message = (f'dropped the last sample (load {dropped[0]:.3g} kg), kept in '
                            f'{self.journal.path}{DROPPED_SUFFIX}; {dropped[1]} samples left')
        self.get_logger().info(response.message)
        return response
