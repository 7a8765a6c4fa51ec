"""
calibrate: collect static samples of a known weight, fit the sensors, write the calibration.

Auto-captures one averaged sample per still period of the joints, appending it to the
samples journal (crash safe, resumed on restart), and reports after each sample how many
sensors the data already identify. Services ~/capture, ~/compute, ~/reset, ~/drop_last
(std_srvs/Trigger); ~/record_excitation and ~/identify_dynamics for the arm's dynamics,
reported on /diagnostics (nodes/calibrate_services.py).
"""
import sys

from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from torque_calib_ros.core.calibration.capture import AutoCapture, PairedCapture
from torque_calib_ros.core.estimation.pairing import PairingBuffer
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.nodes.calibrate_parameters import check_parameters, parameters, Settings
from torque_calib_ros.nodes.calibrate_services import (CalibrateServices, DynamicsServices,
                                                       SampleJournal)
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


class CalibrateNode(Node):
    """
    The calibrate node: its parts wired together (parameters, inputs, capture, services).

    settings: the parameters in force (nodes/calibrate_parameters.py); capture: core's
    AutoCapture; static and dynamics: the services (nodes/calibrate_services.py); once the
    robot model is known, samples (the SampleJournal) and inputs (nodes/plumbing/
    paired_inputs.py PairedInputs, which pairs each gauge sample in core).
    """

    def __init__(self):
        super().__init__(NAME)
        self.exit_code = None
        p = check_parameters(declare_parameters(self, parameters()))
        self.settings = Settings(p, self.get_logger(), self._load_changed)
        self.layout = load_layout(p['sensors_file'])
        self.gauges = GaugeReader(self.layout.names, p['gauge_type'])
        self.capture = AutoCapture(p['still_velocity'], p['still_time'], p['average_window'])
        self.samples = self.inputs = None
        self.add_on_set_parameters_callback(self.settings.validate)
        self.add_post_set_parameters_callback(self.settings.apply)
        self.static = CalibrateServices(self, self.settings, self.capture)
        self.dynamics = DynamicsServices(self, self.settings, self.layout)
        self.robot_description = RobotDescription(
            self, p['robot_description'], p['urdf_file'], self._start)

    def fail(self, text):
        self.get_logger().fatal(text)
        self.exit_code = EXIT_INPUT_ERROR

    def _start(self, urdf):
        p = self.settings.p
        robot = Robot(urdf, gravity=p['gravity'], locked_joints=dict(self.layout.locked_joints))
        self.capture.follow(SegmentRule.of(robot))
        self.samples = SampleJournal(self.get_logger(), self.settings, robot, self.layout)
        self.static.start(self.samples)
        self.dynamics.start(robot, urdf)
        self.inputs = PairedInputs(self, JointStateReader(robot.joint_names, robot), self.gauges,
                                   PairedCapture(self.capture,
                                                 PairingBuffer(p['max_sync_error'])),
                                   self.dynamics.recording.add)
        self.create_subscription(JointState, 'joint_states', self.inputs.on_joint_state,
                                 qos_profile_sensor_data)
        self.create_subscription(self.gauges.message_type, 'gauges', self.inputs.on_gauges,
                                 qos_profile_sensor_data)
        self.create_timer(CAPTURE_POLL_PERIOD, self._poll)

    def _load_changed(self):
        self.capture.load_changed(clock_seconds(self.get_clock()))

    def _poll(self):
        if self.settings.p['auto_capture']:
            sample = self.capture.poll(clock_seconds(self.get_clock()))
            if sample is not None:
                self.samples.record(sample)


def main(args=None):
    argv = sys.argv if args is None else args
    parse_help(NAME, DESCRIPTION, parameters(), argv)
    return run_node(CalibrateNode, NAME, argv)


if __name__ == '__main__':
    sys.exit(main())
