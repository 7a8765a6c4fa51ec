"""
estimator: the external wrench on the tool from calibrated torque sensors, per gauge sample.

Publishes geometry_msgs/WrenchStamped on ee_wrench: the wrench the environment applies ON
the tool, SI units, moment about the origin of header.frame_id (the ee frame, or the base
frame with frame:=base), stamped with the gauge sample's time; with payload_mass set, the
contact wrench only. With dynamics:=full (the default) the links' inertial loads of a
moving arm are taken out as well as their weight (nodes/dynamics.py). The same low-pass
filtered on ee_wrench_filtered, the payload on ~/payload, every change that alters the
wrench on ~/session (a recording of the session replays with `estimate --bag`); services
~/zero and ~/identify_payload (nodes/contact.py). Diagnostics on /diagnostics
(nodes/estimator_diagnostics.py). The per-sample path is core/session/pipeline.py's: this
node converts messages and parameters into its calls, and its results into messages.
"""
import gc
import sys
import time

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from torque_calib_ros.core.compiled import cache_text
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.sample_checks import FRAMES, MODELS, NOMINAL
from torque_calib_ros.core.estimation.stream import HELD, PUBLISHED
from torque_calib_ros.core.files.calibration_file import read_calibration
from torque_calib_ros.core.files.digest import file_sha256
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.core.session.pipeline import Pipeline
from torque_calib_ros.core.session.settings import Settings, StreamSettings
from torque_calib_ros.nodes.contact import ContactNode
from torque_calib_ros.nodes.contact_parameters import CONTACT_PARAMETERS, contact_settings
from torque_calib_ros.nodes.dynamics import check_dynamics, DYNAMICS_PARAMETERS, step_text
from torque_calib_ros.nodes.estimator_diagnostics import EstimatorDiagnostics
from torque_calib_ros.nodes.fault_status import FAULT_PARAMETERS, monitor_settings
from torque_calib_ros.nodes.plumbing.diagnostics import EstimatorHealth
from torque_calib_ros.nodes.plumbing.drops import DropCounter, InputDrops
from torque_calib_ros.nodes.plumbing.messages import fill_wrench, GaugeReader, JointStateReader
from torque_calib_ros.nodes.plumbing.parameters import (declare_parameters, ParameterSpec,
                                                        parse_help, ROBOT_SOURCE_PARAMETERS,
                                                        SYNC_PARAMETERS)
from torque_calib_ros.nodes.plumbing.qos import create_publisher, SUBSCRIPTION_QOS
from torque_calib_ros.nodes.plumbing.robot_description import RobotDescription
from torque_calib_ros.nodes.plumbing.run import EXIT_INPUT_ERROR, run_node
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, time_message

NAME = 'estimator'
# nominal: the baseline without the paper (each gauge as Ctz times the nominal-axis torque).
ESTIMATION_MODELS = MODELS + (NOMINAL,)
DESCRIPTION = __doc__.strip().splitlines()[0]
DIAGNOSTICS_PERIOD = 1.0   # s
_STREAM = StreamSettings()


def link_gravity_parameter(default):
    return ParameterSpec('link_gravity', default, "subtract the links' own weight "
                         '(URDF inertials); the default is what the calibration was '
                         'fit with.')


def parameters(link_gravity=True):
    """All parameters; link_gravity's default comes from the calibration file."""
    return ROBOT_SOURCE_PARAMETERS + SYNC_PARAMETERS + (
        ParameterSpec('calibration_file', '', 'calibration YAML written by the '
                      'calibrate node or `fit` (required).'),
        ParameterSpec('frame', 'ee', 'frame of the published wrench (header.frame_id; '
                      'the moment is about its origin): ee = the ee frame of the '
                      'calibration, base = the robot base frame.',
                      constraints='One of: ee, base.'),
        ParameterSpec('model', '', 'estimation model; empty = the one the calibration '
                      'chose; nominal = the baseline without the paper (each gauge as Ctz '
                      'times the torque about its nominal axis).',
                      constraints='One of: (empty), ' + ', '.join(ESTIMATION_MODELS)
                      + '.'),
        ParameterSpec('force_only', False, 'estimate the force only (3 unknowns, '
                      'moment published as zero): better conditioned with few sensors.'),
        link_gravity_parameter(link_gravity),
        ParameterSpec('stale_timeout', _STREAM.stale_timeout, 'no output when the last joint '
                      'state is older than this [s].', read_only=False, limits=(1e-3, 60.0)),
    ) + DYNAMICS_PARAMETERS + CONTACT_PARAMETERS + FAULT_PARAMETERS


def pipeline_settings(p, contact_p):
    """Return the pipeline's Settings from the node's and its contact features' parameters."""
    return Settings(StreamSettings(p['differentiation_bandwidth'], p['max_sync_error'],
                                   p['stale_timeout'], p['fault_sync_tolerance'],
                                   p['estimator'], p['estimator_bandwidth']),
                    monitor_settings(p), contact_settings(contact_p))


class EstimatorNode(Node):

    def __init__(self):
        super().__init__(NAME)
        self.exit_code = None
        p = declare_parameters(self, [s for s in parameters() if s.name != 'link_gravity'
                                      and s not in CONTACT_PARAMETERS])
        check_dynamics(p)
        path = p['calibration_file']
        if not path:
            raise InputError('parameter calibration_file is required (the calibration YAML '
                             'written by the calibrate node or `fit`)')
        self.calibration = read_calibration(path)
        self.calibration_file = path
        p.update(declare_parameters(
            self, [link_gravity_parameter(self.calibration.link_gravity)]))
        if p['frame'] not in FRAMES:
            raise InputError(f'frame must be ee or base, got {p["frame"]!r}')
        if p['model'] and p['model'] not in ESTIMATION_MODELS:
            raise InputError(f'model must be empty or one of {", ".join(ESTIMATION_MODELS)}, '
                             f'got {p["model"]!r}')
        self.p = p
        self.gauges = GaugeReader(self.calibration.sensor_names, p['gauge_type'])
        self.drops = DropCounter()
        self.inputs = InputDrops(self, self.drops)
        self.pipeline = None
        self.out = WrenchStamped()
        self.health = EstimatorHealth(clock_seconds(self.get_clock()))
        self.pub = create_publisher(self, WrenchStamped, 'ee_wrench')
        self.contact = ContactNode(self, self.calibration.ee_frame)
        self.diagnostics = EstimatorDiagnostics(self)
        self.robot_description = RobotDescription(
            self, p['robot_description'], p['urdf_file'], self._start)
        self.create_timer(DIAGNOSTICS_PERIOD, self.diagnostics.publish)
        self.add_post_set_parameters_callback(self._keep_parameters)

    def fail(self, text):
        self.get_logger().fatal(text)
        self.exit_code = EXIT_INPUT_ERROR

    def _start(self, urdf):
        p, cal = self.p, self.calibration
        robot = Robot(urdf, gravity=cal.gravity, locked_joints=cal.locked_joints)
        try:
            self.estimator = WrenchEstimator(robot, cal, model=p['model'] or None,
                                             frame=p['frame'], force_only=p['force_only'],
                                             link_gravity=p['link_gravity'],
                                             moment_about='frame', dynamics=p['dynamics'])
        except InputError as e:
            raise InputError(f'{self.calibration_file}: {e}') from None
        # The one pipeline from inputs to wrench, the offline `estimate --causal` / --bag's.
        self.pipeline = Pipeline(self.estimator, cal, SegmentRule.of(robot),
                                 pipeline_settings(p, self.contact.p), self.contact.payload,
                                 file_sha256(self.calibration_file))
        monitor = self.pipeline.monitor
        if monitor.residual_test_off:
            self.get_logger().warning(f'fault monitor: residual test off: '
                                      f'{monitor.residual_test_off}')
        if self.estimator.dynamics != p['dynamics']:
            self.get_logger().warning('dynamics: static: the URDF gives the links no mass, '
                                      'so there are no inertial loads to model')
        for name, reason in self.estimator.dropped.items():
            self.get_logger().warning(f'sensor {name} is not used: {reason}')
        if cal.inertials_text():
            self.get_logger().info(cal.inertials_text())
        self.gauges.required = self.estimator.usable
        self.joints = JointStateReader(robot.joint_names, robot)
        self.out.header.frame_id = cal.ee_frame if p['frame'] == 'ee' else robot.base_frame
        self.contact.start(self.pipeline, self.out.header.frame_id)
        # Compiled (or loaded from the cache) before the first message can arrive: the
        # estimator's kernels, then the whole pipeline's on a throwaway copy of the stream.
        ready, step = self.estimator.warm_up()
        ready += self.pipeline.rehearse()
        self.get_logger().info(
            f'{cache_text()}: ready in {ready:.2f} s; the step (kinematics, loads, solve) '
            f'{step * 1e6:.0f} us median here, {step * 1e3 * 100:.1f} % of a 1 kHz period; '
            'the CPU per message with the monitor and ROS is on /diagnostics')
        self.get_logger().info(f'{p["estimator"]} estimator: {step_text(self.pipeline)}')
        self.create_subscription(JointState, 'joint_states', self._on_joint_state,
                                 SUBSCRIPTION_QOS)
        self.create_subscription(self.gauges.message_type, 'gauges', self._on_gauges,
                                 SUBSCRIPTION_QOS)
        self.get_logger().info(
            f'{self.estimator.model} model, {self.estimator.dynamics} dynamics, '
            f'{len(self.estimator.usable)} of {len(cal.sensors)} sensors, wrench ON the tool '
            f'in {self.out.header.frame_id} axes on {self.pub.topic_name}')
        # What start-up made (modules, models, calibration) is never garbage, yet every full
        # collection would walk it: about 15 ms with the sample stream waiting. Frozen, the
        # collector only sees what the samples allocate.
        gc.freeze()

    def _keep_parameters(self, params):
        # Set before the robot model arrives, they are what the pipeline starts with.
        for param in params:
            if param.name in self.p:
                self.p[param.name] = param.value

    def _on_joint_state(self, msg):
        read = self.inputs.read_joint_state(self.joints, msg)
        if read is not None:
            now, stamp, positions, velocities = read
            self._use(self.pipeline.joint_state(stamp, now, positions, velocities))

    def _on_gauges(self, msg):
        start = time.perf_counter()
        now = clock_seconds(self.get_clock())
        self.health.gauge_received(now)
        read = self.inputs.read(self.gauges, msg, now, 'gauge message')
        if read is None:
            return
        readings, stamp = read
        # The output carries the gauge's own stamp message: seconds as a float would round
        # it by up to ~0.1 us.
        stamp_msg = time_message(now) if stamp is None else msg.header.stamp
        self._use(self.pipeline.gauge(readings, stamp, now, (stamp_msg, start)))

    def _use(self, result):
        """Publish, report or count what the pipeline made of one gauge sample."""
        if result is None or result.kind == HELD:
            return
        if result.fault is not None:
            self.diagnostics.fault_seen(result.fault, result.arrival)
        if result.kind != PUBLISHED:
            self.inputs.drop(result.error, result.arrival, 'gauge message')
            return
        estimate = result.estimate
        stamp_msg, start = result.tag
        out = self.out
        out.header.stamp = stamp_msg
        fill_wrench(out, estimate.wrench)
        self.pub.publish(out)
        self.contact.published(out, result)
        self.health.wrench_published(estimate, time.perf_counter() - start)


def main(args=None):
    argv = sys.argv if args is None else args
    parse_help(NAME, DESCRIPTION, parameters(), argv)
    return run_node(EstimatorNode, NAME, argv)


if __name__ == '__main__':
    sys.exit(main())
