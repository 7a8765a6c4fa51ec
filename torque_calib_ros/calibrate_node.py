"""
calibrate: collect static samples of a known weight, fit the sensors, write the calibration.

Auto-captures one averaged sample per still period of the joints, appending it to the
samples journal (crash safe, resumed on restart), and reports after each sample how many
sensors the data already identify. Services ~/capture, ~/compute, ~/reset (std_srvs/Trigger).
"""
import math
import sys

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from torque_calib_ros import ros_io
from torque_calib_ros.capture import AutoCapture
from torque_calib_ros.core.calibration_file import write_calibration
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation import MODELS
from torque_calib_ros.core.fit import fit_calibration, fit_sensor, MIN_SAMPLES
from torque_calib_ros.core.layout import load_layout
from torque_calib_ros.core.robot import LoadModel, Robot, STANDARD_GRAVITY
from torque_calib_ros.journal import CalibrationJournal

NAME = 'calibrate'
DESCRIPTION = __doc__.strip().splitlines()[0]
FIT_MODELS = ('auto',) + MODELS
# How often the still-period logic is polled [s]: adds at most this to each dwell.
CAPTURE_POLL_PERIOD = 0.02
MAX_MASS = 1000.0   # kg
MM = 1e3            # per m


def parameters():
    return ros_io.ROBOT_SOURCE_PARAMETERS + ros_io.SYNC_PARAMETERS + (
        ros_io.ParameterSpec('sensors_file', '', 'sensor layout YAML (required; e.g. the '
                             "package's config/sensors.yaml for the bundled arm)."),
        ros_io.ParameterSpec('output_file', 'calibration.yaml', 'where ~/compute writes the '
                             'calibration (atomically).'),
        ros_io.ParameterSpec('journal_file', '', 'samples CSV, appended and flushed per sample '
                             'and resumed on restart; empty = beside output_file '
                             '(<output>.samples.csv).'),
        ros_io.ParameterSpec('load_mass', 0.0, 'the known weight on the tool now [kg] (0 = '
                             'unloaded); each sample records the value in force when taken.',
                             read_only=False, limits=(0.0, MAX_MASS)),
        ros_io.ParameterSpec('load_com', [0.0, 0.0, 0.0], 'its centre of mass in the ee frame '
                             '[x, y, z] [m].', read_only=False,
                             constraints='Three finite numbers.'),
        ros_io.ParameterSpec('gravity', list(STANDARD_GRAVITY), 'gravity in base coordinates '
                             '[m/s^2]: not straight down when the base is mounted tilted (the sim '
                             'logs its value).'),
        ros_io.ParameterSpec('model', 'auto', 'model ~/compute chooses: auto picks the one with '
                             'the lower held-out force error.', read_only=False,
                             constraints='One of: ' + ', '.join(FIT_MODELS) + '.'),
        ros_io.ParameterSpec('auto_capture', True, 'take a sample whenever the joints have been '
                             'still for still_time.', read_only=False),
        ros_io.ParameterSpec('still_time', 0.5, 'joints still this long make a still period '
                             '[s].', limits=(0.0, 600.0)),
        ros_io.ParameterSpec('still_velocity', 0.01, 'joints slower than this are still '
                             '[rad/s].', limits=(0.0, 100.0)),
        ros_io.ParameterSpec('average_window', 0.3, 'gauges are averaged over the last this '
                             'many seconds of the still period [s].', limits=(0.001, 600.0)),
        ros_io.ParameterSpec('min_samples', MIN_SAMPLES, '~/compute refuses with fewer samples.',
                             limits=(MIN_SAMPLES, 10**9)),
    )


def check_load_com(value):
    values = list(value)
    if len(values) != 3 or not all(isinstance(v, float) and math.isfinite(v) for v in values):
        raise InputError(f'load_com must be 3 finite numbers [x, y, z] in m, got {values}')
    return np.array(values)


class CalibrateNode(ros_io.PairedInputs, Node):

    def __init__(self):
        super().__init__(NAME)
        self.exit_code = None
        p = ros_io.declare_parameters(self, parameters())
        if not p['sensors_file']:
            raise InputError('parameter sensors_file is required (the sensor layout YAML)')
        if p['model'] not in FIT_MODELS:
            raise InputError(f'model must be one of {", ".join(FIT_MODELS)}, got {p["model"]!r}')
        gravity = list(p['gravity'])
        if len(gravity) != 3 or not all(math.isfinite(g) for g in gravity):
            raise InputError(f'gravity must be 3 finite numbers, got {gravity}')
        self.p = p
        self.load_mass = p['load_mass']
        self.load_com = check_load_com(p['load_com'])
        self.layout = load_layout(p['sensors_file'])
        self.gauges = ros_io.GaugeReader(self.layout.names, p['gauge_type'])
        self.pairing = ros_io.PairingBuffer(p['max_sync_error'])
        self.capture = AutoCapture(p['still_velocity'], p['still_time'], p['average_window'])
        self.drops = ros_io.DropCounter()
        self.journal = None
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        for name, callback in (('~/capture', self._on_capture), ('~/compute', self._on_compute),
                               ('~/reset', self._on_reset)):
            self.create_service(Trigger, name, callback)
        self.robot_description = ros_io.RobotDescription(
            self, p['robot_description'], p['urdf_file'], self._start)

    def fail(self, text):
        self.get_logger().fatal(text)
        self.exit_code = ros_io.EXIT_INPUT_ERROR

    def _start(self, urdf):
        self.robot = Robot(urdf, gravity=self.p['gravity'])
        self.loads = LoadModel(self.robot, self.layout)
        self.joints = ros_io.JointStateReader(self.robot.joint_names, self.robot)
        self.journal = CalibrationJournal(self.p['journal_file'], self.p['output_file'],
                                          self.robot, self.layout)
        self.sample_loads = [self._theoretical_loads(s) for s in self.journal.rows()]
        if self.sample_loads:
            self.get_logger().info(f'resumed {len(self.sample_loads)} samples from journal '
                                   f'{self.journal.path}: {self._identifiable_text()}')
        else:
            self.get_logger().info(f'new journal {self.journal.path}')
        self.create_subscription(JointState, 'joint_states', self._on_joint_state,
                                 qos_profile_sensor_data)
        self.create_subscription(self.gauges.message_type, 'gauges', self._on_gauges,
                                 qos_profile_sensor_data)
        self.create_timer(CAPTURE_POLL_PERIOD, self._poll)

    def _validate_parameters(self, params):
        for param in params:
            try:
                if param.name == 'load_com':
                    check_load_com(param.value)
                elif param.name == 'load_mass' and not (math.isfinite(param.value)
                                                        and param.value >= 0.0):
                    raise InputError(f'load_mass must be >= 0 kg, got {param.value}')
                elif param.name == 'model' and param.value not in FIT_MODELS:
                    raise InputError(f'model must be one of {", ".join(FIT_MODELS)}')
            except InputError as e:
                return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        now = ros_io.clock_seconds(self.get_clock())
        for param in params:
            if param.name == 'load_mass':
                self.load_mass = param.value
                self.capture.load_changed(now)
            elif param.name == 'load_com':
                self.load_com = check_load_com(param.value)
                self.capture.load_changed(now)
            elif param.name in ('model', 'auto_capture'):
                self.p[param.name] = param.value
        if any(p.name in ('load_mass', 'load_com') for p in params):
            self.get_logger().info(f'load now {self.load_mass:.3f} kg at '
                                   f'{self.load_com.tolist()} m')

    def _joint_state_read(self, now, positions, velocities):
        self.capture.joint_state(now, positions, velocities)

    def _on_gauges(self, msg):
        now = ros_io.clock_seconds(self.get_clock())
        try:
            readings, stamp = self.gauges.read(msg)
        except ros_io.MessageError as e:
            self._drop(e, now, 'gauge message')
            return
        self._use_gauge(readings, stamp, now)

    def _use_gauge(self, readings, stamp, arrival, may_hold=True):
        try:
            joint = self.pairing.pair(stamp, arrival)
        except ros_io.MessageError as e:
            if not (may_hold and self.pairing.hold((readings, stamp, arrival), stamp, e)):
                self._drop(e, arrival, 'gauge message')
            return
        self.capture.gauge(arrival, arrival if stamp is None else stamp, joint.positions,
                           readings)

    def _poll(self):
        if self.p['auto_capture']:
            sample = self.capture.poll(ros_io.clock_seconds(self.get_clock()))
            if sample is not None:
                self._record(sample)

    def _theoretical_loads(self, row):
        stamp, mass, com, positions, readings = row
        return self.loads.theoretical_loads(self.robot.configuration(positions), mass, com)

    def _record(self, sample):
        row = (sample.stamp, self.load_mass, self.load_com, sample.positions, sample.readings)
        try:
            self.journal.append(*row)
        except OSError as e:
            # Not counted: what is not on disk would not survive a restart either.
            text = f'sample not recorded: cannot write journal {self.journal.path}: {e.strerror}'
            self.get_logger().error(text)
            return text
        self.sample_loads.append(self._theoretical_loads(row))
        text = (f'sample {len(self.sample_loads)} (load {self.load_mass:.2f} kg): '
                f'{self._identifiable_text()}')
        self.get_logger().info(text)
        return text

    def _identifiable_text(self):
        n = len(self.layout.names)
        count = len(self.sample_loads)
        if count < MIN_SAMPLES:
            return f'identifiable 0/{n} sensors (a fit needs {MIN_SAMPLES} samples)'
        loads = np.stack(self.sample_loads)
        readings = self.journal.readings()
        missing = [spec.name for k, spec in enumerate(self.loads.layout.sensors)
                   if not fit_sensor(spec, loads[:, k], readings[:, k]).identifiable]
        text = f'identifiable {n - len(missing)}/{n} sensors'
        return text + (f' (not yet: {", ".join(missing)})' if missing else '')

    def _not_started(self, response):
        response.success = False
        response.message = 'no robot model yet (waiting for robot_description)'
        return response

    def _on_capture(self, request, response):
        if self.journal is None:
            return self._not_started(response)
        now = ros_io.clock_seconds(self.get_clock())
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
            cal = fit_calibration(self.robot, self.layout, samples, model=self.p['model'])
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
        self.get_logger().info(response.message)
        return response

    def _on_reset(self, request, response):
        if self.journal is None:
            return self._not_started(response)
        try:
            kept = self.journal.start_over()
        except OSError as e:
            response.success = False
            response.message = f'cannot rename journal {self.journal.path}: {e.strerror}'
            return response
        self.sample_loads = []
        self.capture.load_changed(ros_io.clock_seconds(self.get_clock()))
        response.success = True
        response.message = (f'started over: the old journal is kept as {kept}' if kept
                            else 'started over (the journal was empty)')
        self.get_logger().info(response.message)
        return response


def summary(cal, path):
    held_out = ', '.join(f'{m} {v:.3f} N' for m, v in cal.held_out_force_rms.items())
    lines = [f'calibration written to {path}: {cal.samples} samples, model {cal.model} '
             f'(held-out force RMS: {held_out or "n/a"})']
    for s in cal.sensors:
        if not s.identifiable:
            lines.append(f'{s.spec.name}: NOT identifiable: {s.reason}')
            continue
        f = s.frame
        lines.append(f'{s.spec.name}: gamma {f.gamma:.4g}, axis tilt '
                     f'({math.degrees(f.alpha_x):.2f}, {math.degrees(f.alpha_y):.2f}) deg, '
                     f'offset ({MM * f.l_x:.1f}, {MM * f.l_y:.1f}) mm, '
                     f'crosstalk {s.crosstalk_percent:.0f} %, '
                     f'residual {s.residual_rms:.3g}')
    return '\n'.join(lines)


def main(args=None):
    argv = sys.argv if args is None else args
    ros_io.parse_help(NAME, DESCRIPTION, parameters(), argv)
    return ros_io.run_node(CalibrateNode, NAME, argv)


if __name__ == '__main__':
    sys.exit(main())
