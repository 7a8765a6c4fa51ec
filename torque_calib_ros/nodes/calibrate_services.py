"""
The calibrate node's services (std_srvs/Trigger), the static fit's and the dynamics'.

~/capture, ~/compute, ~/reset and ~/drop_last for the static samples (CalibrateServices);
~/record_excitation and ~/identify_dynamics for the arm's dynamics from a run of it moving,
with their /diagnostics (DynamicsServices).

A recording's file is opened in the service call, so that a path it cannot write fails the
call with the reason; a write failure later stops the recording and is an ERROR on
/diagnostics and in the log, never an exception in the gauge callback. The samples format
has no empty cells, so a joint state without velocities in a run recorded with them cannot
be written: such rows are counted and said (log, diagnostics, the identification's answer).
The identification (10-25 s) runs in a worker thread: the service answers at once and the
executor keeps serving the topics, the other services and the diagnostics meanwhile; the
result goes to the log and to /diagnostics.
"""
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from std_srvs.srv import Trigger

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.calibration.progress import summary
from torque_calib_ros.core.calibration.report import report_path, write_report
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.pairing import JointSample
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.files.journal import beside_output, DROPPED_SUFFIX
from torque_calib_ros.core.files.samples import read_samples
from torque_calib_ros.core.identification.run_recording import (DYNAMICS_SUFFIX,
                                                                identify_recording, RUN_SUFFIX,
                                                                RunRecorder)
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes.plumbing.diagnostics import (diagnostic_array, DIAGNOSTICS_QOS_DEPTH,
                                                         DIAGNOSTICS_TOPIC)
from torque_calib_ros.nodes.plumbing.qos import create_publisher
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds

DIAGNOSTICS_PERIOD = 1.0   # s


class DynamicsServices:
    """
    Record a run of the arm moving, and identify its dynamics from it off the executor.

    The node sets `p`, `journal` (None until the robot model is known), `robot`, `urdf`
    (the URDF text the model was built from), `layout` and `pairing`; it calls
    `_create_dynamics` once, and `_record_moving` with each paired gauge sample while
    `recording_since` is not None. Its answers are CalibrateServices' (`_refuse`).
    """

    recorder = None          # RunRecorder of the last ~/record_excitation
    recording_since = None   # clock time it started; None when not recording

    def _create_dynamics(self):
        self.without_velocities = 0   # rows of the recording that had to be left out
        self.recording_error = None   # why the last recording stopped early, if it did
        # (state, text, monotonic start): written by the worker thread, read by the timer;
        # one tuple assignment, so a reader never sees half of it.
        self.identification = ('idle', '', None)
        self._worker = None
        self.pub_diagnostics = create_publisher(self, DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                DIAGNOSTICS_QOS_DEPTH)
        self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics)

    def _joint_sample(self, stamp, arrival, positions, velocities):
        # With the velocities: a recorded run keeps what the driver measured.
        return JointSample(stamp, arrival, positions, velocities)

    def _record_moving(self, joint, readings, stamp, arrival):
        """Add one paired gauge sample to the run being recorded (its instant's joints)."""
        if arrival - self.recording_since > self.p['max_excitation_time']:
            self._stop_recording()
            self.get_logger().warning(f'~/record_excitation: stopped after '
                                      f'{self.p["max_excitation_time"]:g} s '
                                      f'(max_excitation_time): {self._recording_text()}')
            return
        joint, _ = self.pairing.joint_at(stamp, joint)
        velocities = joint.velocities
        if velocities is not None and not np.isfinite(velocities).all():
            velocities = None      # a message without (some) velocities: none, not NaN cells
        try:
            written = self.recorder.add(joint.stamp if stamp is None else stamp,
                                        joint.positions, velocities, readings)
        except OSError as e:
            self._stop_recording()
            self.recording_error = (f'~/record_excitation stopped: cannot write '
                                    f'{self.recorder.path}: {e.strerror or e}; kept '
                                    f'{self._recording_text()}')
            self.get_logger().error(self.recording_error)
            self._publish_diagnostics()     # at once, not at the next period
            return
        self.without_velocities += not written

    def _recording_text(self, recorder=None):
        recorder = recorder or self.recorder
        text = f'{recorder.rows} rows of {recorder.path}'
        if self.without_velocities:
            text += (f' ({self.without_velocities} joint states without velocities left out: '
                     'the run has v: columns)')
        return text

    def _stop_recording(self):
        """End the recording, keeping what reached the file."""
        self.recording_since = None
        try:
            self.recorder.close()
        except OSError:
            pass        # a failed write stopped it, and is what the caller says

    def _on_record_excitation(self, request, response):
        if self.journal is None:
            return self._not_started(response)
        if self.recording_since is not None:
            self._stop_recording()
            self.get_logger().info('~/record_excitation: called again, a new recording '
                                   f'replaces {self._recording_text()}')
        path = self.p['excitation_file'] or beside_output(self.p['output_file'], RUN_SUFFIX)
        try:
            # Opened here, not at the first row: a path that cannot be written fails this
            # call, not the gauge callback after the call said yes.
            open(path, 'w').close()
        except OSError as e:
            self.recorder = None
            return self._refuse(response, f'cannot record into {path}: {e.strerror or e}')
        self.recorder = RunRecorder(path, self.robot.joint_names, self.layout.names)
        self.without_velocities = 0
        self.recording_error = None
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
        if self._worker is not None and self._worker.is_alive():
            return self._refuse(response, 'already identifying (for '
                                f'{time.monotonic() - self.identification[2]:.0f} s): wait '
                                'for its result on /diagnostics or in the log')
        recorder = self.recorder
        if recorder is None or not recorder.rows:
            return self._refuse(response, 'nothing recorded: call ~/record_excitation, move '
                                'the arm, then call ~/identify_dynamics')
        if self.recording_since is not None:
            self._stop_recording()
        self.recorder = None
        out = self.p['dynamics_output_file'] or beside_output(self.p['output_file'],
                                                              DYNAMICS_SUFFIX)
        what = self._recording_text(recorder)
        started = time.monotonic()
        self.identification = ('running', what, started)
        self._worker = threading.Thread(target=self._identify,
                                        args=(recorder, out, what, started),
                                        name='identify_dynamics', daemon=True)
        self._worker.start()
        response.success = True
        response.message = (f'started: identifying the dynamics from {what}; the result, '
                            f'written to {out}, comes on /diagnostics and in the log')
        self.get_logger().info(response.message)
        return response

    def _identify(self, recorder, out, what, started):
        """Worker thread: identify and write; the outcome goes to the log and diagnostics."""
        try:
            # A model of its own: the callbacks use the node's meanwhile.
            robot = Robot(self.urdf, gravity=self.p['gravity'],
                          locked_joints=dict(self.layout.locked_joints))
            cal = read_calibration(self.p['output_file'])
            cal.check_robot(robot)
            samples = read_samples(recorder.path, robot.joint_names, cal.sensor_names,
                                   loads=False)
            result, _ = identify_recording(robot, cal, samples, recorder.path)
            write_calibration(out, result.calibration)
        except InputError as e:
            outcome = ('failed', f'refused: {e}')
        except OSError as e:
            outcome = ('failed', f'cannot read or write: {e.filename}: {e.strerror}')
        except Exception as e:   # noqa: B902 - a thread's exception would vanish unsaid
            outcome = ('failed', f'identification failed: {type(e).__name__}: {e}')
        else:
            outcome = ('done', '\n'.join([what] + result.lines + [f'wrote {out}']))
        self.identification = (outcome[0], outcome[1], started)
        log = self.get_logger()
        (log.info if outcome[0] == 'done' else log.error)(
            f'~/identify_dynamics {outcome[0]} after {time.monotonic() - started:.1f} s: '
            f'{outcome[1]}')

    def _dynamics_status(self):
        state, text, since = self.identification
        level, message = DiagnosticStatus.OK, f'identification {state}'
        if self.recording_since is not None:
            message = f'recording: {self.recorder.rows} rows'
        if state == 'running':
            message += f' ({time.monotonic() - since:.0f} s)'
        if self.without_velocities:
            level = DiagnosticStatus.WARN
            message += f'; {self.without_velocities} joint states without velocities left out'
        if state == 'failed' or self.recording_error:
            level = DiagnosticStatus.ERROR
            message = self.recording_error or text
        values = {'recording': self.recording_since is not None,
                  'file': '' if self.recorder is None else self.recorder.path,
                  'rows': 0 if self.recorder is None else self.recorder.rows,
                  'rows_without_velocities': self.without_velocities,
                  'identification': state, 'identification_result': text}
        return DiagnosticStatus(level=level, name=f'{self.get_fully_qualified_name()}: dynamics',
                                message=message,
                                values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])

    def _publish_diagnostics(self):
        self.pub_diagnostics.publish(diagnostic_array([self._dynamics_status()],
                                                      clock_seconds(self.get_clock())))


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
                               ('~/drop_last', self._on_drop_last),
                               ('~/record_excitation', self._on_record_excitation),
                               ('~/identify_dynamics', self._on_identify_dynamics)):
            self.create_service(Trigger, name, callback)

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
