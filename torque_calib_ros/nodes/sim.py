"""
sim: a simulated arm whose torque sensors crosstalk like the paper's Table 1.

Publishes joint_states, gauges, the true external wrench (sim/true_wrench: ON the tool, tool
axes, moment about its origin, frame_id = the ee frame, like ee_wrench), robot_description
and, on sim/phase, what the arm is doing from which stamp on. Its routines play an
operator's calibration session (static poses, unloaded and with a weight at two points,
setting the calibrate node's load parameters) and a validation session (pushes of 0-5 N on
the tool, still and while the arm sways). The gauges carry the links' full dynamic loads
along the commanded trajectory.
"""
import sys

from geometry_msgs.msg import WrenchStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from torque_calib_ros.core.calibration.poses_file import read_poses
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.sensor_model.nominal import DEFAULT_NOISE
from torque_calib_ros.nodes.plumbing.messages import fill_wrench, GaugeReader
from torque_calib_ros.nodes.plumbing.package_files import bundled_file
from torque_calib_ros.nodes.plumbing.parameters import (declare_parameters, ParameterSpec,
                                                        parse_help, SYNC_PARAMETERS)
from torque_calib_ros.nodes.plumbing.qos import create_publisher
from torque_calib_ros.nodes.plumbing.robot_description import (ROBOT_DESCRIPTION_QOS,
                                                               ROBOT_DESCRIPTION_TOPIC,
                                                               urdf_from_parameters)
from torque_calib_ros.nodes.plumbing.run import run_node
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, time_message
from torque_calib_ros.nodes.remote_load import RemoteLoad
from torque_calib_ros.sim.routine import (calibration_steps, mount_gravity, MOUNT_TILT,
                                          planned_steps, RoutinePlayer, ROUTINES, SWAY_FREQUENCY,
                                          validation_steps)
from torque_calib_ros.sim.truth import CALIBRATION_BAR, table1_sensors, TruthArm

NAME = 'sim'
DESCRIPTION = __doc__.strip().splitlines()[0]
ROUTINE_TOPIC = 'sim/routine'
TRUE_WRENCH_TOPIC = 'sim/true_wrench'
# 'still', 'move', 'settle' or 'moving <peak joint speed>', then ' from <stamp in ns>': the
# phase of every tick stamped from then on. Transient local, so a late listener learns the
# last few.
PHASE_TOPIC = 'sim/phase'
PHASE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
NS = 1_000_000_000


def phase_message(phase, stamp):
    return String(data=f'{phase} from {stamp.sec * NS + stamp.nanosec}')


def parse_phase(text):
    """-> (phase, first stamp in ns) of a sim/phase message."""
    phase, _, stamp = text.rpartition(' from ')
    return phase, int(stamp)


def parameters():
    return (
        ParameterSpec('urdf_file', bundled_file('urdf', 'arm6.urdf'),
                      'URDF of the simulated arm (published on robot_description).'),
        ParameterSpec('sensors_file', bundled_file('config', 'sensors.yaml'),
                      'sensor layout of the simulated arm (gauge order).'),
        ParameterSpec('rate', 500.0, 'publishing rate of joint_states and gauges [Hz].',
                      limits=(1.0, 5000.0)),
        SYNC_PARAMETERS[0],
        ParameterSpec('mount_tilt', MOUNT_TILT, 'the base is mounted tilted by this angle '
                      'about its x axis [deg], so gravity excites the base-yaw sensor. '
                      'Give the calibrate node the same gravity (logged at start, in '
                      'base coordinates).', limits=(-90.0, 90.0)),
        ParameterSpec('noise_torque', DEFAULT_NOISE, 'gauge noise, one sigma, in N m about each '
                      'sensing axis.', limits=(0.0, 10.0)),
        ParameterSpec('seed', 0, 'random seed of the sensor biases, poses and noise.',
                      limits=(0, 2**31 - 1)),
        ParameterSpec('routine', 'calibration', 'what the arm does; setting it starts '
                      'that routine over from the current pose.', read_only=False,
                      constraints='One of: ' + ', '.join(ROUTINES) + '.'),
        ParameterSpec('calibrate_node', 'calibrate', 'node whose load_mass/load_com '
                      'the calibration routine sets, through its '
                      'set_parameters_atomically service (empty: nobody is told).'),
        ParameterSpec('poses_per_load', 40, 'calibration poses per load (unloaded, '
                      'then the weight at each load_coms point).', limits=(1, 100000)),
        ParameterSpec('load_mass', 0.5, 'calibration weight [kg].', limits=(0.0, 100.0)),
        ParameterSpec('load_coms', [c for point in CALIBRATION_BAR for c in point],
                      'centres of mass of the weight in the ee frame, x y z per point '
                      '[m]; two points off the line through the last wrist link make '
                      'the last wrist sensor identifiable.'),
        ParameterSpec('move_time', 0.6, 'duration of each move between poses [s]; the '
                      "validation's moves take longer where the URDF's joint velocity "
                      'limits say so.',
                      limits=(0.01, 60.0)),
        ParameterSpec('dwell_time', 1.0, 'time still at each calibration pose [s]; '
                      "must exceed the calibrate node's still_time.",
                      limits=(0.01, 600.0)),
        ParameterSpec('validation_poses', 12, 'poses of the validation routine.',
                      limits=(1, 100000)),
        ParameterSpec('max_force', 5.0, 'peak push of the validation routine [N].',
                      limits=(0.0, 1000.0)),
        ParameterSpec('ramp_time', 2.0, 'each validation push rises to max_force and '
                      'back to zero over this time [s].', limits=(0.01, 600.0)),
        ParameterSpec('moving_poses', 4, 'validation pushes while the arm sways, per '
                      'moving_speeds entry, after one sway without contact (0: still '
                      'pushes only).', limits=(0, 100000)),
        ParameterSpec('moving_speeds', [0.5, 1.0], 'peak joint speeds of the validation '
                      f'sways: every joint on a {SWAY_FREQUENCY:g} Hz sinusoid [rad/s].'),
        ParameterSpec('joint_velocities', True, 'fill JointState.velocity; false: positions '
                      'only, as from a driver that sends no velocities.'),
        ParameterSpec('poses_file', '', 'poses YAML from `plan`: the calibration routine '
                      'visits these poses with their loads, in order (empty: '
                      'poses_per_load random poses per load).'),
    )


class SimNode(Node):

    def __init__(self):
        super().__init__(NAME)
        self.exit_code = None
        p = declare_parameters(self, parameters())
        self.p = p
        if p['routine'] not in ROUTINES:
            raise InputError(f'routine must be one of {", ".join(ROUTINES)}, '
                             f'got {p["routine"]!r}')
        coms = np.asarray(p['load_coms'], dtype=float)
        if coms.size == 0 or coms.size % 3 or not np.all(np.isfinite(coms)):
            raise InputError(f'load_coms must be x y z triples, got {list(p["load_coms"])}')
        self.load_coms = coms.reshape(-1, 3)
        speeds = np.asarray(p['moving_speeds'], dtype=float)
        if not (np.all(np.isfinite(speeds)) and np.all(speeds > 0)):
            raise InputError(f'moving_speeds must be positive joint speeds [rad/s], '
                             f'got {list(p["moving_speeds"])}')
        self.moving_speeds = speeds.tolist()
        urdf = urdf_from_parameters('', p['urdf_file'])
        gravity = mount_gravity(p['mount_tilt'])
        self.robot = Robot(urdf, gravity=gravity)
        self.planned = read_poses(p['poses_file'], self.robot) if p['poses_file'] else None
        layout = load_layout(p['sensors_file'])
        self.gauges = GaugeReader(layout.names, p['gauge_type'])
        seed = p['seed']
        self.arm = TruthArm(self.robot, layout,
                            table1_sensors(p['noise_torque'], np.random.default_rng(seed)))
        self.noise = np.random.default_rng([seed, 1])
        self.ee_frame = layout.ee_frame
        self.routines_started = 0
        self.player = None
        self.positions = np.zeros(len(self.robot.joint_names))
        self.routine = None
        self.routine_done = False
        self._requested_routine = p['routine']

        self.pub_joints = create_publisher(self, JointState, 'joint_states')
        self.pub_gauges = create_publisher(self, self.gauges.message_type, 'gauges')
        self.pub_truth = create_publisher(self, WrenchStamped, TRUE_WRENCH_TOPIC)
        self.pub_routine = create_publisher(self, String, ROUTINE_TOPIC, ROBOT_DESCRIPTION_QOS)
        self.pub_phase = create_publisher(self, String, PHASE_TOPIC, PHASE_QOS)
        self.phase = None
        self.pub_urdf = create_publisher(self, String, ROBOT_DESCRIPTION_TOPIC,
                                         ROBOT_DESCRIPTION_QOS)
        self.pub_urdf.publish(String(data=urdf))
        self.remote_load = RemoteLoad(self, p['calibrate_node'],
                                      lambda load, now: self.player.confirm_load(load, now))
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_timer(1.0 / p['rate'], self._tick)
        g = ', '.join(f'{v:.5f}' for v in gravity)
        self.get_logger().info(
            f'{len(self.robot.joint_names)} joints, {len(layout.names)} sensors '
            f'({p["gauge_type"]} gauges) at {p["rate"]:g} Hz. Mount tilted '
            f'{p["mount_tilt"]:g} deg about base x: gravity in base coordinates is [{g}]; '
            f'give the calibrate node -p gravity:="[{g}]"')

    def _validate_parameters(self, params):
        for param in params:
            if param.name == 'routine' and param.value not in ROUTINES:
                return SetParametersResult(successful=False, reason='routine must be one of '
                                           + ', '.join(ROUTINES))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        for param in params:
            if param.name == 'routine':
                self._requested_routine = param.value

    def _start_routine(self, name, now):
        rng = np.random.default_rng([self.p['seed'], 2, self.routines_started])
        self.routines_started += 1
        p = self.p
        if name == 'calibration' and self.planned is not None:
            steps = planned_steps(self.planned, p['move_time'], p['dwell_time'])
        elif name == 'calibration':
            steps = calibration_steps(self.robot, rng, p['poses_per_load'], p['load_mass'],
                                      self.load_coms, p['move_time'], p['dwell_time'])
        elif name == 'validation':
            steps = validation_steps(self.robot, rng, p['validation_poses'], p['max_force'],
                                     p['move_time'], p['ramp_time'], p['moving_poses'],
                                     self.moving_speeds, start=self.positions)
        else:
            steps = []
        # The calibration routine hangs its own weights; validation pushes an unloaded tool.
        keep_load = name == 'idle' and self.player is not None
        load = (self.player.load_mass, self.player.load_com) if keep_load else (0.0, (0, 0, 0))
        self.player = RoutinePlayer(steps, self.positions, now, *load)
        self.routine = name
        self.routine_done = False
        self.remote_load.forget()
        self.pub_routine.publish(String(data=f'{name} running'))
        self.get_logger().info(f'routine {name}: {len(steps)} steps')

    def _tick(self):
        now = clock_seconds(self.get_clock())
        if self._requested_routine is not None:
            self._start_routine(self._requested_routine, now)
            self._requested_routine = None
        state = self.player.state(now)
        self.positions = state.positions
        if state.pending_load is not None:
            self.remote_load.tell(state.pending_load, now)
        # At rest the model's still path gives the same loads at half the cost.
        moving = state.velocities.any() or state.accelerations.any()
        z, external = self.arm.measure(state.positions, wrench_ee=state.wrench,
                                       load_kg=state.load_mass, load_com=state.load_com,
                                       rng=self.noise,
                                       velocities=state.velocities if moving else None,
                                       accelerations=state.accelerations if moving else None)
        self._publish(now, state, z, external)
        if state.done and not self.routine_done:
            self.routine_done = True
            self.pub_routine.publish(String(data=f'{self.routine} done'))
            self.get_logger().info(f'routine {self.routine} done')

    def _publish(self, now, state, z, external):
        stamp = time_message(now)
        if state.phase != self.phase:
            self.phase = state.phase
            self.pub_phase.publish(phase_message(state.phase, stamp))
        js = JointState()
        js.header.stamp = stamp
        js.name = self.robot.joint_names
        js.position = state.positions.tolist()
        if self.p['joint_velocities']:
            js.velocity = state.velocities.tolist()
        self.pub_joints.publish(js)
        if self.gauges.gauge_type == 'array':
            gauges = Float64MultiArray(data=z.tolist())
        else:
            gauges = JointState(name=self.gauges.sensor_names, effort=z.tolist())
            gauges.header.stamp = stamp
        self.pub_gauges.publish(gauges)
        truth = WrenchStamped()
        truth.header.stamp = stamp
        truth.header.frame_id = self.ee_frame
        fill_wrench(truth, external)
        self.pub_truth.publish(truth)


def main(args=None):
    argv = sys.argv if args is None else args
    parse_help(NAME, DESCRIPTION, parameters(), argv)
    return run_node(SimNode, NAME, argv)


if __name__ == '__main__':
    sys.exit(main())
