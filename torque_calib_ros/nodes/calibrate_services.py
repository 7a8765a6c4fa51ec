"""
The calibrate node's services (std_srvs/Trigger), the static fit's and the dynamics'.

~/capture, ~/compute, ~/reset and ~/drop_last for the static samples (CalibrateServices,
over the SampleJournal of the samples taken); ~/record_excitation and ~/identify_dynamics for
the arm's dynamics from a run of it moving (RunRecording), with their /diagnostics
(DynamicsServices). Objects the node holds; each is refused until the robot model is known.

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
from torque_calib_ros.core.calibration.progress import CalibrationProgress, summary
from torque_calib_ros.core.calibration.report import report_path, write_report
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.files.journal import beside_output, CalibrationJournal, DROPPED_SUFFIX
from torque_calib_ros.core.files.samples import read_samples
from torque_calib_ros.core.identification.run_recording import (DYNAMICS_SUFFIX,
                                                                identify_recording, RUN_SUFFIX,
                                                                RunRecorder)
from torque_calib_ros.core.model.robot import LoadModel, Robot
from torque_calib_ros.nodes.plumbing.diagnostics import (diagnostic_array, DIAGNOSTICS_QOS_DEPTH,
                                                         DIAGNOSTICS_TOPIC)
from torque_calib_ros.nodes.plumbing.qos import create_publisher
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds

DIAGNOSTICS_PERIOD = 1.0   # s
NOT_STARTED = 'no robot model yet (waiting for robot_description)'


def refuse(response, message):
    """Answer a call with a failure saying why."""
    response.success = False
    response.message = message
    return response


def create_services(node, services, started):
    """Create Trigger services {name: callback}, refused while started() is False."""
    def guarded(callback):
        def serve(request, response):
            if not started():
                return refuse(response, NOT_STARTED)
            return callback(request, response)
        return serve
    for name, callback in services.items():
        node.create_service(Trigger, name, guarded(callback))


class SampleJournal:
    """
    The static samples taken: appended to the journal (crash safe), and what they identify.

    Opened once the robot model is known: resumes the journal's samples (said in the log).
    settings: nodes/calibrate_parameters.py Settings (the load each sample records).
    """

    def __init__(self, logger, settings, robot, layout):
        self.logger = logger
        self.settings = settings
        self.robot = robot
        self.layout = layout
        self.journal = CalibrationJournal(settings.p['journal_file'], settings.p['output_file'],
                                          robot, layout, noise=True)
        self.progress = CalibrationProgress(robot, LoadModel(robot, layout))
        self.progress.reload(self.journal.rows())
        if len(self.progress):
            logger.info(f'resumed {len(self.progress)} samples from journal '
                        f'{self.journal.path}: {self.text()}')
        else:
            logger.info(f'new journal {self.journal.path}')

    def record(self, sample):
        """Journal one sample (a StillMean) with the load in force: -> the line said of it."""
        mass, com = self.settings.load_mass, self.settings.load_com
        try:
            self.journal.append(sample.stamp, mass, com, sample.positions, sample.readings,
                                noise=sample.noise)
        except OSError as e:
            # Not counted: what is not on disk would not survive a restart either.
            text = f'sample not recorded: cannot write journal {self.journal.path}: {e.strerror}'
            self.logger.error(text)
            return text
        self.progress.add(mass, com, sample.positions)
        text = f'sample {len(self.progress)} (load {mass:.2f} kg): {self.text()}'
        self.logger.info(text)
        return text

    def text(self):
        """Say how many sensors the samples so far identify."""
        return self.progress.text(self.journal.readings())


class CalibrateServices:
    """
    Capture a sample now, fit and write the calibration, start over, drop the last sample.

    node: the calibrate node (services, clock, log); settings: its Settings; capture: its
    core AutoCapture. start(samples) hands over the SampleJournal once the robot model is
    known; until then every call is refused.
    """

    def __init__(self, node, settings, capture):
        self.node = node
        self.settings = settings
        self.capture = capture
        self.samples = None
        create_services(node, {'~/capture': self._on_capture, '~/compute': self._on_compute,
                               '~/reset': self._on_reset, '~/drop_last': self._on_drop_last},
                        lambda: self.samples is not None)

    def start(self, samples):
        self.samples = samples

    def _now(self):
        return clock_seconds(self.node.get_clock())

    def _on_capture(self, request, response):
        p = self.settings.p
        sample = self.capture.capture_now(self._now())
        if sample is None:
            return refuse(response, 'no paired gauge and joint samples in the last '
                          f'{p["average_window"]:g} s')
        response.success = True
        response.message = self.samples.record(sample)
        if sample.speed > p['still_velocity']:
            response.message += (f'; warning: joints were moving (up to {sample.speed:.3g} '
                                 'rad/s) during the averaging window')
        return response

    def _on_compute(self, request, response):
        p, robot = self.settings.p, self.samples.robot
        samples = self.samples.journal.read()
        if len(samples) < p['min_samples']:
            return refuse(response, f'only {len(samples)} samples; min_samples is '
                          f'{p["min_samples"]}')
        try:
            cal = fit_calibration(robot, self.samples.layout, samples, model=p['model'],
                                  link_inertia=p['link_inertia'],
                                  mass_prior=p['mass_prior'], com_prior=p['com_prior'])
            write_calibration(p['output_file'], cal)
        except InputError as e:
            refuse(response, f'refused: {e}')
        except OSError as e:
            refuse(response, f'cannot write {p["output_file"]}: {e.strerror}')
        else:
            response.success = True
            response.message = summary(cal, p['output_file'])
            if p['write_report']:
                response.message += '\n' + self._report(cal, samples)
        self.node.get_logger().info(response.message)
        return response

    def _report(self, cal, samples):
        path = report_path(self.settings.p['output_file'])
        try:
            write_report(path, self.samples.robot, cal, samples)
        except (OSError, InputError) as e:
            return f'report not written: {path}: {getattr(e, "strerror", None) or e}'
        return f'report written to {path}'

    def _on_reset(self, request, response):
        journal = self.samples.journal
        try:
            kept = journal.start_over()
        except OSError as e:
            return refuse(response, f'cannot rename journal {journal.path}: {e.strerror}')
        self.samples.progress.clear()
        self.capture.load_changed(self._now())
        response.success = True
        response.message = (f'started over: the old journal is kept as {kept}' if kept
                            else 'started over (the journal was empty)')
        self.node.get_logger().info(response.message)
        return response

    def _on_drop_last(self, request, response):
        journal = self.samples.journal
        try:
            dropped = journal.drop_last()
        except OSError as e:
            return refuse(response, f'cannot rewrite journal {journal.path}: {e.strerror}')
        response.success = dropped is not None
        if dropped is None:
            response.message = 'nothing to drop: the journal has no sample'
            return response
        self.samples.progress.reload(journal.rows())
        response.message = (f'dropped the last sample (load {dropped[0]:.3g} kg), kept in '
                            f'{journal.path}{DROPPED_SUFFIX}; {dropped[1]} samples left')
        self.node.get_logger().info(response.message)
        return response


class RunRecording:
    """
    The run of the arm moving that ~/record_excitation records, one row per paired gauge.

    Each row: the gauge sample with the joint state of its instant (positions, measured
    velocities) into a RunRecorder's samples CSV. logger: the node's; max_time: it stops
    by itself after this long [s]; on_failure(): called when a write failed and stopped it.
    """

    def __init__(self, logger, max_time, on_failure):
        self.logger = logger
        self.max_time = max_time
        self.on_failure = on_failure
        self.recorder = None           # RunRecorder of the last ~/record_excitation
        self.since = None              # clock time it started; None when not recording
        self.without_velocities = 0    # rows of the recording that had to be left out
        self.error = None              # why the last recording stopped early, if it did

    def start(self, recorder, now):
        self.recorder = recorder
        self.without_velocities = 0
        self.error = None
        self.since = now

    def add(self, state, readings, stamp, arrival):
        """One paired gauge sample (state: the JointSample at its instant), if recording."""
        if self.since is None:
            return
        if arrival - self.since > self.max_time:
            self.stop()
            self.logger.warning(f'~/record_excitation: stopped after {self.max_time:g} s '
                                f'(max_excitation_time): {self.text()}')
            return
        velocities = state.velocities
        if velocities is not None and not np.isfinite(velocities).all():
            velocities = None      # a message without (some) velocities: none, not NaN cells
        try:
            written = self.recorder.add(state.stamp if stamp is None else stamp,
                                        state.positions, velocities, readings)
        except OSError as e:
            self.stop()
            self.error = (f'~/record_excitation stopped: cannot write {self.recorder.path}: '
                          f'{e.strerror or e}; kept {self.text()}')
            self.logger.error(self.error)
            self.on_failure()
            return
        self.without_velocities += not written

    def text(self, recorder=None):
        recorder = recorder or self.recorder
        text = f'{recorder.rows} rows of {recorder.path}'
        if self.without_velocities:
            text += (f' ({self.without_velocities} joint states without velocities left out: '
                     'the run has v: columns)')
        return text

    def stop(self):
        """End the recording, keeping what reached the file."""
        self.since = None
        try:
            self.recorder.close()
        except OSError:
            pass        # a failed write stopped it, and is what the caller says


class DynamicsServices:
    """
    Record a run of the arm moving, and identify its dynamics from it off the executor.

    node: the calibrate node (services, timer, clock, log); settings: its Settings; layout:
    the sensor layout. start(robot, urdf) once the robot model is known (urdf: the text it
    was built from); until then both calls are refused. The node hands each paired gauge
    sample to recording.add.
    """

    def __init__(self, node, settings, layout):
        self.node = node
        self.settings = settings
        self.layout = layout
        self.robot = self.urdf = None
        self.recording = RunRecording(node.get_logger(), settings.p['max_excitation_time'],
                                      self.publish_diagnostics)
        # (state, text, monotonic start): written by the worker thread, read by the timer;
        # one tuple assignment, so a reader never sees half of it.
        self.identification = ('idle', '', None)
        self.worker = None
        self.pub_diagnostics = create_publisher(node, DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                DIAGNOSTICS_QOS_DEPTH)
        node.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics)
        create_services(node, {'~/record_excitation': self._on_record_excitation,
                               '~/identify_dynamics': self._on_identify_dynamics},
                        lambda: self.robot is not None)

    def start(self, robot, urdf):
        self.robot, self.urdf = robot, urdf

    def _on_record_excitation(self, request, response):
        p, recording, log = self.settings.p, self.recording, self.node.get_logger()
        if recording.since is not None:
            recording.stop()
            log.info('~/record_excitation: called again, a new recording replaces '
                     f'{recording.text()}')
        path = p['excitation_file'] or beside_output(p['output_file'], RUN_SUFFIX)
        try:
            # Opened here, not at the first row: a path that cannot be written fails this
            # call, not the gauge callback after the call said yes.
            open(path, 'w').close()
        except OSError as e:
            recording.recorder = None
            return refuse(response, f'cannot record into {path}: {e.strerror or e}')
        recording.start(RunRecorder(path, self.robot.joint_names, self.layout.names),
                        clock_seconds(self.node.get_clock()))
        response.success = True
        response.message = (f'recording the arm moving into {path}: play the excitation '
                            '(plan --excitation) with nothing touching the tool, then call '
                            '~/identify_dynamics')
        log.info(response.message)
        return response

    def _on_identify_dynamics(self, request, response):
        p, recording = self.settings.p, self.recording
        if self.worker is not None and self.worker.is_alive():
            return refuse(response, 'already identifying (for '
                          f'{time.monotonic() - self.identification[2]:.0f} s): wait for its '
                          'result on /diagnostics or in the log')
        recorder = recording.recorder
        if recorder is None or not recorder.rows:
            return refuse(response, 'nothing recorded: call ~/record_excitation, move the arm, '
                          'then call ~/identify_dynamics')
        if recording.since is not None:
            recording.stop()
        recording.recorder = None
        out = p['dynamics_output_file'] or beside_output(p['output_file'], DYNAMICS_SUFFIX)
        what = recording.text(recorder)
        started = time.monotonic()
        self.identification = ('running', what, started)
        self.worker = threading.Thread(target=self._identify, args=(recorder, out, what, started),
                                       name='identify_dynamics', daemon=True)
        self.worker.start()
        response.success = True
        response.message = (f'started: identifying the dynamics from {what}; the result, '
                            f'written to {out}, comes on /diagnostics and in the log')
        self.node.get_logger().info(response.message)
        return response

    def _identify(self, recorder, out, what, started):
        """Worker thread: identify and write; the outcome goes to the log and diagnostics."""
        p = self.settings.p
        try:
            # A model of its own: the callbacks use the node's meanwhile.
            robot = Robot(self.urdf, gravity=p['gravity'],
                          locked_joints=dict(self.layout.locked_joints))
            cal = read_calibration(p['output_file'])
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
        log = self.node.get_logger()
        (log.info if outcome[0] == 'done' else log.error)(
            f'~/identify_dynamics {outcome[0]} after {time.monotonic() - started:.1f} s: '
            f'{outcome[1]}')

    def _status(self):
        state, text, since = self.identification
        recording = self.recording
        recorder, without = recording.recorder, recording.without_velocities
        level, message = DiagnosticStatus.OK, f'identification {state}'
        if recording.since is not None:
            message = f'recording: {recorder.rows} rows'
        if state == 'running':
            message += f' ({time.monotonic() - since:.0f} s)'
        if without:
            level = DiagnosticStatus.WARN
            message += f'; {without} joint states without velocities left out'
        if state == 'failed' or recording.error:
            level = DiagnosticStatus.ERROR
            message = recording.error or text
        values = {'recording': recording.since is not None,
                  'file': '' if recorder is None else recorder.path,
                  'rows': 0 if recorder is None else recorder.rows,
                  'rows_without_velocities': without,
                  'identification': state, 'identification_result': text}
        return DiagnosticStatus(level=level,
                                name=f'{self.node.get_fully_qualified_name()}: dynamics',
                                message=message,
                                values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])

    def publish_diagnostics(self):
        self.pub_diagnostics.publish(diagnostic_array([self._status()],
                                                      clock_seconds(self.node.get_clock())))
