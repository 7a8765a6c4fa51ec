"""The sim node over DDS: what it publishes, its truth convention, its operator routine."""
import bisect

from conftest import ARM_URDF, SENSORS
from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from torque_calib_ros.core.calibration.pose_planning import plan_poses
from torque_calib_ros.core.calibration.poses_file import write_poses
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes.plumbing.robot_description import ROBOT_DESCRIPTION_QOS
from torque_calib_ros.nodes.sim import parse_phase, PHASE_QOS
from torque_calib_ros.sim.routine import mount_gravity
from torque_calib_ros.sim.truth import CALIBRATION_BAR, table1_sensors, TruthArm
from torque_calib_ros.tools.demo.processes import NodeProcess, Session

pytestmark = pytest.mark.ros

STARTUP = 30.0
WAIT = 60.0
SEED = 4
NS = 1_000_000_000


def key(stamp):
    return stamp.sec * NS + stamp.nanosec


class Listener:

    def __init__(self, session, gauge_type):
        node = session.node
        self.joints, self.gauges, self.truth, self.routine = {}, {}, {}, []
        node.create_subscription(JointState, 'joint_states',
                                 lambda m: self.joints.__setitem__(key(m.header.stamp), m),
                                 qos_profile_sensor_data)
        if gauge_type == 'array':
            node.create_subscription(Float64MultiArray, 'gauges',
                                     lambda m: self.gauges.__setitem__(len(self.gauges), m),
                                     qos_profile_sensor_data)
        else:
            node.create_subscription(JointState, 'gauges',
                                     lambda m: self.gauges.__setitem__(key(m.header.stamp), m),
                                     qos_profile_sensor_data)
        node.create_subscription(WrenchStamped, 'sim/true_wrench',
                                 lambda m: self.truth.__setitem__(key(m.header.stamp), m),
                                 qos_profile_sensor_data)
        node.create_subscription(String, 'sim/routine', lambda m: self.routine.append(m.data),
                                 ROBOT_DESCRIPTION_QOS)
        self.phases = []
        node.create_subscription(String, 'sim/phase', lambda m: self.phases.append(m.data),
                                 PHASE_QOS)


def test_validation_routine_publishes_the_truth_it_applies(tmp_path):
    """
    Gauges equal the truth model for the published joints and true wrench (noise off).

    So sim/true_wrench has the ee_wrench convention: ON the tool, tool0 axes. While the arm
    sways the gauges carry the links' full dynamics along the published motion.
    """
    with Session('listener') as session, NodeProcess('nodes.sim', str(tmp_path / 'sim.log'), {
            'routine': 'validation', 'gauge_type': 'joint_state', 'noise_torque': 0.0,
            'seed': SEED, 'validation_poses': 4, 'move_time': 0.2, 'ramp_time': 0.6,
            'moving_poses': 1, 'moving_speeds': [1.0], 'calibrate_node': ''}):
        heard = Listener(session, 'joint_state')
        session.spin_until(lambda: 'validation done' in heard.routine, WAIT, 'validation done')
        urdf = []
        session.node.create_subscription(String, 'robot_description',
                                         lambda m: urdf.append(m.data),
                                         ROBOT_DESCRIPTION_QOS)
        session.spin_until(lambda: urdf, WAIT, 'the latched robot_description')
    assert urdf[0] == ARM_URDF.read_text()
    robot = Robot.from_file(ARM_URDF, gravity=mount_gravity(20.0))
    layout = load_layout(SENSORS)
    assert all(m.name == robot.joint_names for m in heard.joints.values())
    assert all(m.header.frame_id == 'tool0' for m in heard.truth.values())
    forces = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]
                       for m in heard.truth.values()])
    peak = np.linalg.norm(forces, axis=1).max()   # ramped to 5 N, sampled at 500 Hz
    assert 4.5 < peak <= 5.0 + 1e-9
    arm = TruthArm(robot, layout, table1_sensors(0.0, np.random.default_rng(SEED)))
    ticks = sorted(set(heard.joints) & set(heard.gauges) & set(heard.truth))
    assert len(ticks) > 100
    phases = sorted((start, phase) for phase, start in map(parse_phase, heard.phases))
    assert 'moving 1' in {phase for _, phase in phases}
    checked = {'still': 0, 'moving 1': 0}
    dynamic = []
    for before, t, after in list(zip(ticks, ticks[1:], ticks[2:]))[::25]:
        if before < phases[0][0]:
            continue   # before the oldest phase heard
        phase, *others = {phases[bisect.bisect_right(phases, (k, '~')) - 1][1]
                          for k in (before, t, after)}
        if others or phase not in checked:   # across a change of phase: no derivative
            continue
        gauges = heard.gauges[t]
        assert list(gauges.name) == layout.names
        w = heard.truth[t].wrench
        v = [np.array(heard.joints[k].velocity) for k in (before, t, after)]
        # The acceleration is not published: the three-point derivative of the velocities
        # (second order on the uneven tick spacing).
        h0, h1 = (t - before) / NS, (after - t) / NS
        a = ((v[1] - v[0]) * h1 / h0 + (v[2] - v[1]) * h0 / h1) / (h0 + h1)
        still = phase == 'still'
        expected = arm.readings(heard.joints[t].position,
                                wrench_ee=[w.force.x, w.force.y, w.force.z,
                                           w.torque.x, w.torque.y, w.torque.z],
                                velocities=None if still else v[1],
                                accelerations=None if still else a)
        if still:
            assert list(gauges.effort) == pytest.approx(expected.tolist(), rel=1e-9)
        else:
            # The stamps come from float seconds (~0.2 us steps at this epoch): 1e-4 of a tick.
            assert np.linalg.norm(gauges.effort - expected) < 1e-3 * np.linalg.norm(expected)
            static = arm.readings(heard.joints[t].position, wrench_ee=[
                w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z])
            dynamic.append(np.linalg.norm(gauges.effort - static) / np.linalg.norm(static))
        checked[phase] += 1
    assert min(checked.values()) > 10
    assert max(dynamic) > 0.01   # the inertial loads are more than the tolerance above


def fake_calibrate(session):
    """Stand in for the calibrate node: a node with its load parameters that records sets."""
    target = Node('fake_calibrate', context=session.context)
    session.executor.add_node(target)
    target.declare_parameter('load_mass', 0.0)
    target.declare_parameter('load_com', [0.0, 0.0, 0.0])
    loads = []

    def record(params):
        loads.append({p.name: p.value for p in params})
        return SetParametersResult(successful=True)
    target.add_on_set_parameters_callback(record)
    return target, loads


def test_calibration_routine_sets_the_load_on_the_calibrate_node(tmp_path):
    """The sim waits for the node's parameter service, then sets each load in turn."""
    with Session('listener') as session:
        target, loads = fake_calibrate(session)
        with NodeProcess('nodes.sim', str(tmp_path / 'sim.log'), {
                'routine': 'calibration', 'calibrate_node': '/fake_calibrate',
                'poses_per_load': 2, 'move_time': 0.1, 'dwell_time': 0.1}):
            heard = Listener(session, 'array')
            session.spin_until(lambda: 'calibration done' in heard.routine, WAIT,
                               'calibration done')
        target.destroy_node()
    assert [(d['load_mass'], list(d['load_com'])) for d in loads] == [
        (0.0, [0.0, 0.0, 0.0])] + [(0.5, list(point)) for point in CALIBRATION_BAR]
    assert all(len(m.data) == 8 for m in heard.gauges.values())
    moving = [m for m in heard.joints.values() if np.abs(m.velocity).max() > 0.01]
    still = [m for m in heard.joints.values() if not np.any(m.velocity)]
    assert moving and still


def test_calibration_routine_plays_a_poses_file(tmp_path):
    """With poses_file the sim visits the planned poses in order, with the planned loads."""
    robot = Robot.from_file(ARM_URDF, gravity=mount_gravity(20.0))
    plan = plan_poses(robot, load_layout(SENSORS), 12, 0.5, CALIBRATION_BAR, candidates=40)
    write_poses(tmp_path / 'poses.yaml', plan, robot, 0.5)
    with Session('listener') as session:
        target, loads = fake_calibrate(session)
        with NodeProcess('nodes.sim', str(tmp_path / 'sim.log'), {
                'routine': 'calibration', 'calibrate_node': '/fake_calibrate',
                'poses_file': str(tmp_path / 'poses.yaml'), 'move_time': 0.1,
                'dwell_time': 0.1}):
            heard = Listener(session, 'array')
            session.spin_until(lambda: 'calibration done' in heard.routine, WAIT,
                               'calibration done')
        target.destroy_node()
    planned = [(p.load_kg, list(p.load_com)) for p in plan.poses]
    changes = [planned[0]] + [b for a, b in zip(planned, planned[1:]) if a != b]
    assert [(d['load_mass'], list(d['load_com'])) for d in loads] == changes
    still = np.array([m.position for m in heard.joints.values() if not np.any(m.velocity)])
    for pose in plan.poses:   # every planned pose is held
        assert np.abs(still - pose.positions).max(axis=1).min() < 1e-6   # file: 6 decimals


def test_a_bad_poses_file_stops_the_sim_with_one_line(tmp_path):
    (tmp_path / 'poses.yaml').write_text('poses: [{q: {knee: 0.0}}]\n')
    with NodeProcess('nodes.sim', str(tmp_path / 'sim.log'),
                     {'poses_file': str(tmp_path / 'poses.yaml')}) as sim:
        assert sim.wait(STARTUP) == 2
        assert 'poses[0]: unknown joints knee' in sim.log()
