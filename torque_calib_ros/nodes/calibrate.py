"""
calibrate: collect static samples of a known weight, fit the sensors, write the calibration.

Auto-captures one averaged sample per still period of the joints, appending it to the
samples journal (crash safe, resumed on restart), and reports after each sample how many
sensors the data already identify. Services ~/capture, ~/compute, ~/reset, ~/drop_last
(std_srvs/Trigger); ~/record_excitation and ~/identify_dynamics for the arm's dynamics,
reported on /diagnostics (nodes/calibrate_services.py).
"""
import math
import sys

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from torque_calib_ros.core.calibration.capture import AutoCapture
from torque_calib_ros.core.calibration.progress import CalibrationProgress
from torque_calib_ros.core.errors import InputError, MessageError
from torque_calib_ros.core.estimation.pairing import PairingBuffer
from torque_calib_ros.core.files.journal import CalibrationJournal
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import LoadModel, Robot
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.nodes.calibrate_parameters import (check_changed_parameter, check_load_com,
                                                         parameters)
from torque_calib_ros.nodes.calibrate_services import CalibrateServices, DynamicsServices
from torque_calib_ros.nodes.plumbing.drops import DropCounter
from torque_calib_ros.nodes.plumbing.messages import GaugeReader, JointStateReader
from torque_calib_ros.nodes.plumbing.paired_inputs import PairedInputs
from torque_calib_ros.nodes.plumbing.parameters import declare_parameters, parse_help
from torque_calib_ros.nodes.plumbing.robot_description import RobotDescription
from torque_calib_ros.nodes.plumbing.run import EXIT_INPUT_ERROR, run_node
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds

NAME = 'calibrate'
DESCRIPTION = __doc__.strip().splitlines()[0]
# How often the still-period logic is polled [s]: adds at most this to each dwell.
CAPTURE_POLL_PERIOD = 0.02


class CalibrateNode(CalibrateServices, DynamicsServices, PairedInputs, Node):

    def __init__(self):
        super().__init__(NAME)
        self.exit_code = None
        p = declare_parameters(self, parameters())
        if not p['sensors_file']:
            raise InputError('parameter sensors_file is required (the sensor layout YAML)')
        check_changed_parameter('model', p['model'])
        check_changed_parameter('link_inertia', p['link_inertia'])
        gravity = list(p['gravity'])
        if len(gravity) != 3 or not all(math.isfinite(g) for g in gravity):
            raise InputError(f'gravity must be 3 finite numbers, got {gravity}')
        self.p = p
        self.load_mass = p['load_mass']
        self.load_com = check_load_com(p['load_com'])
        self.layout = load_layout(p['sensors_file'])
        self.gauges = GaugeReader(self.layout.names, p['gauge_type'])
        self.pairing = PairingBuffer(p['max_sync_error'])
        self.capture = AutoCapture(p['still_velocity'], p['still_time'], p['average_window'])
        self.drops = DropCounter()
        self.journal = None
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._create_services()
        self._create_dynamics()
        self.robot_description = RobotDescription(
            self, p['robot_description'], p['urdf_file'], self._start)

    def fail(self, text):
        self.get_logger().fatal(text)
        self.exit_code = EXIT_INPUT_ERROR

    def _start(self, urdf):
        self.urdf = urdf
        self.robot = Robot(urdf, gravity=self.p['gravity'],
                           locked_joints=dict(self.layout.locked_joints))
        self.joints = JointStateReader(self.robot.joint_names, self.robot)
        self.capture.follow(SegmentRule.of(self.robot))
        self.journal = CalibrationJournal(self.p['journal_file'], self.p['output_file'],
                                          self.robot, self.layout, noise=True)
        self.progress = CalibrationProgress(self.robot, LoadModel(self.robot, self.layout))
        self.progress.reload(self.journal.rows())
        if len(self.progress):
            self.get_logger().info(f'resumed {len(self.progress)} samples from journal '
                                   f'{self.journal.path}: {self._progress_text()}')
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
                check_changed_parameter(param.name, param.value)
            except InputError as e:
                return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        now = clock_seconds(self.get_clock())
        for param in params:
            if param.name == 'load_mass':
                self.load_mass = param.value
                self.capture.load_changed(now)
            elif param.name == 'load_com':
                self.load_com = check_load_com(param.value)
                self.capture.load_changed(now)
            elif param.name in ('model', 'auto_capture', 'write_report', 'link_inertia',
                                'mass_prior', 'com_prior'):
                self.p[param.name] = param.value
        if any(p.name in ('load_mass', 'load_com') for p in params):
            self.get_logger().info(f'load now {self.load_mass:.3f} kg at '
                                   f'{self.load_com.tolist()} m')

    def _joint_state_read(self, now, stamp, positions, velocities):
        self.capture.joint_state(now, stamp, positions, velocities)

    def _on_gauges(self, msg):
        now = clock_seconds(self.get_clock())
        read = self._read(self.gauges, msg, now, 'gauge message')
        if read is not None:
            self._use_gauge(*read, now)

    def _use_gauge(self, readings, stamp, arrival, may_hold=True):
        try:
            joint = self.pairing.pair(stamp, arrival)
        except MessageError as e:
            if not (may_hold and self.pairing.hold((readings, stamp, arrival), stamp, e)):
                self._drop(e, arrival, 'gauge message')
            return
        self.capture.gauge(arrival, arrival if stamp is None else stamp, joint.positions,
                           readings)
        if self.recording_since is not None:
            self._record_moving(joint, readings, stamp, arrival)

    def _poll(self):
        if self.p['auto_capture']:
            sample = self.capture.poll(clock_seconds(self.get_clock()))
            if sample is not None:
                self._record(sample)

    def _record(self, sample):
        row = (sample.stamp, self.load_mass, self.load_com, sample.positions, sample.readings)
        try:
            self.journal.append(*row, noise=sample.noise)
        except OSError as e:
            # Not counted: what is not on disk would not survive a restart either.
            text = f'sample not recorded: cannot write journal {self.journal.path}: {e.strerror}'
            self.get_logger().error(text)
            return text
        self.progress.add(self.load_mass, self.load_com, sample.positions)
        text = (f'sample {len(self.progress)} (load {self.load_mass:.2f} kg): '
                f'{self._progress_text()}')
        self.get_logger().info(text)
        return text

    def _progress_text(self):
        return self.progress.text(self.journal.readings())


def main(args=None):
    argv = sys.argv if args is None else args
    parse_help(NAME, DESCRIPTION, parameters(), argv)
    return run_node(CalibrateNode, NAME, argv)


if __name__ == '__main__':
    sys.exit(main())
