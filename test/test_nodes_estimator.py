"""The estimator node over DDS: signs and frames, bad messages, stale inputs, diagnostics."""
import math

from conftest import ARM_URDF, MIXED_AXES_URDF, ROOT, SENSORS
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.sensor_model.calibration import LinkInertia, LinkInertial
from torque_calib_ros.nodes.plumbing.messages import GAUGE_MESSAGE
from torque_calib_ros.nodes.plumbing.robot_description import ROBOT_DESCRIPTION_QOS
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, stamp_seconds, time_message
from torque_calib_ros.sim.truth import random_sensor, table1_sensors, TruthArm
from torque_calib_ros.sim.urdf_errors import perturb_inertials
from torque_calib_ros.tools.demo.processes import NodeProcess, Session

pytestmark = pytest.mark.ros

STARTUP = 30.0          # s for a node process to come up
WAIT = 10.0             # s for anything that should happen promptly
QUIET = 0.5             # s of listening to be sure nothing comes
STALE_TIMEOUT = 0.2     # s, the estimator's setting in these tests
POSE = np.array([0.3, -1.2, 1.4, -0.9, 1.1, 0.4])
TOLERANCE = 1e-6        # N: the oracle calibration and noiseless gauges are exact


class Arm:
    """The true arm, the oracle calibration of it, and the gauges it produces."""

    def __init__(self, folder):
        self.robot = Robot.from_file(ARM_URDF)
        self.layout = load_layout(SENSORS)
        self.truth = TruthArm(self.robot, self.layout,
                              table1_sensors(0.01, np.random.default_rng(3)))
        self.calibration = str(folder / 'oracle.yaml')
        write_calibration(self.calibration, self.truth.oracle_calibration())

    def gauges(self, wrench_ee, q=POSE):
        return self.truth.readings(q, wrench_ee=np.asarray(wrench_ee, dtype=float)).tolist()

    def ee_rotation(self, q=POSE):
        return self.truth.loads.evaluate(self.robot.configuration(q)).ee_rotation

    def ee_position(self, q=POSE):
        return self.truth.loads.evaluate(self.robot.configuration(q)).ee_position


class Feed:
    """The probe's side: publishes joint states and gauges, collects ee_wrench by stamp."""

    def __init__(self, session, arm, gauge_type):
        node = session.node
        self.session, self.arm, self.gauge_type = session, arm, gauge_type
        self.js = node.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
        self.gauge_pub = node.create_publisher(GAUGE_MESSAGE[gauge_type], 'gauges',
                                               qos_profile_sensor_data)
        self.out = []
        self.diagnostics = []
        node.create_subscription(WrenchStamped, 'ee_wrench', self.out.append,
                                 qos_profile_sensor_data)
        node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)
        self.clock = node.get_clock()
        session.spin_until(lambda: self.js.get_subscription_count() > 0
                           and self.gauge_pub.get_subscription_count() > 0
                           and node.count_publishers('ee_wrench') > 0, WAIT, 'discovery')

    def now(self):
        return clock_seconds(self.clock)

    def joints(self, stamp, q=POSE, names=None):
        msg = JointState(name=names or self.arm.robot.joint_names, position=list(q))
        msg.header.stamp = time_message(stamp)
        self.js.publish(msg)

    def gauges(self, stamp, readings, names=None):
        if self.gauge_type == 'array':
            self.gauge_pub.publish(Float64MultiArray(data=readings))
            return
        msg = JointState(name=names or self.arm.layout.names, effort=readings)
        msg.header.stamp = time_message(stamp)
        self.gauge_pub.publish(msg)

    def pair(self, readings, names=None):
        stamp = self.now()
        self.joints(stamp)
        self.gauges(stamp, readings, names)
        return time_message(stamp)

    def wrench_for(self, readings):
        """
        Publish until the estimate of these gauges comes back (best-effort transport).

        Stamped gauges are recognised by their stamp; array gauges carry none, so the last
        output after a quiet moment is taken.
        """
        stamps, start = [], len(self.out)

        def arrived():
            stamps.append(self.pair(readings))
            self.session.spin_for(0.05)
            if self.gauge_type == 'array':
                return len(self.out) > start
            return any(m.header.stamp in stamps for m in self.out)
        self.session.spin_until(arrived, WAIT, 'an ee_wrench')
        if self.gauge_type == 'array':
            self.session.spin_for(QUIET)
            return self.out[-1]
        return next(m for m in self.out if m.header.stamp in stamps)


def force(msg):
    return np.array([msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z])


def moment(msg):
    return np.array([msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z])


@pytest.fixture(scope='module')
def arm(tmp_path_factory):
    return Arm(tmp_path_factory.mktemp('estimator'))


@pytest.fixture(scope='module')
def stamped(arm, tmp_path_factory):
    """Start an estimator fed joint_state gauges with stamps, the URDF from urdf_file."""
    log = tmp_path_factory.mktemp('stamped') / 'estimator.log'
    with Session('probe_stamped') as session, NodeProcess('nodes.estimator', str(log), {
            'calibration_file': arm.calibration, 'urdf_file': str(ARM_URDF),
            'gauge_type': 'joint_state', 'stale_timeout': STALE_TIMEOUT}) as node:
        node.wait_for_log('wrench ON the tool', STARTUP)
        yield node, Feed(session, arm, 'joint_state')


def test_a_push_along_tool_z_comes_out_as_plus_fz_in_tool0(arm, stamped):
    node, feed = stamped
    push = [0.0, 0.0, 3.0, 0.0, 0.0, 0.0]
    msg = feed.wrench_for(arm.gauges(push))
    assert msg.header.frame_id == 'tool0'
    assert force(msg) == pytest.approx([0.0, 0.0, 3.0], abs=TOLERANCE)
    assert moment(msg) == pytest.approx([0.0, 0.0, 0.0], abs=TOLERANCE)
    pull = feed.wrench_for(arm.gauges([-2.0, 1.0, 0.0, 0.0, 0.0, 0.1]))
    assert force(pull) == pytest.approx([-2.0, 1.0, 0.0], abs=TOLERANCE)
    assert moment(pull) == pytest.approx([0.0, 0.0, 0.1], abs=TOLERANCE)


def test_output_is_stamped_with_the_gauge_sample_time(arm, stamped):
    node, feed = stamped
    feed.joints(100.0)
    feed.joints(100.004)
    odd = time_message(100.002)
    odd.nanosec += 123   # not representable as float seconds: must come back as it went
    msg = JointState(name=arm.layout.names, effort=arm.gauges([0, 1.0, 0, 0, 0, 0]))
    msg.header.stamp = odd

    def published():
        feed.joints(100.0)
        feed.gauge_pub.publish(msg)
        feed.session.spin_for(0.05)
        return any(m.header.stamp == odd for m in feed.out)
    feed.session.spin_until(published, WAIT, 'the odd stamp back')


@pytest.mark.parametrize('what, names, readings, warning', [
    ('wrong length', None, [1.0] * 7, '8 names and 7 efforts'),
    ('unknown names', ['s1', 's2', 's3', 's4', 's5', 's6', 'upper_arm_bend', 'forearm_bend',
                       'elbow_x'], [1.0] * 9, 'unknown sensors elbow_x'),
    ('missing sensors', ['s1', 's2', 's3', 's4', 's5', 's6', 'upper_arm_bend'], [1.0] * 7,
     'sensors missing: forearm_bend'),
    ('NaN', None, [1.0] * 3 + [math.nan] + [1.0] * 4, 'NaN or inf (s4)'),
    ('inf', None, [1.0] * 7 + [math.inf], 'NaN or inf (forearm_bend)'),
])
def test_bad_gauge_messages_are_dropped_with_a_warning(arm, stamped, what, names, readings,
                                                       warning):
    node, feed = stamped
    bad_stamps = []

    def warned():
        bad_stamps.append(feed.pair(readings, names))
        feed.session.spin_for(0.05)
        return warning in node.log()
    feed.session.spin_until(warned, WAIT, f'the warning about {what}')
    good = feed.wrench_for(arm.gauges([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))   # still alive
    assert force(good) == pytest.approx([1.0, 0.0, 0.0], abs=TOLERANCE)
    assert node.alive()
    assert not [m for m in feed.out if m.header.stamp in bad_stamps]


def test_a_second_publisher_of_some_joints_is_merged_not_dropped(arm, stamped):
    """
    Messages of a joint subset (a second publisher on /joint_states) update those joints.

    After full joint states they make no state of their own (the arm's driver drives) and
    are no drop: the estimate stays right (core/model/joint_states.py; every case of the
    merge in test_nodes_messages.py).
    """
    node, feed = stamped
    names = arm.robot.joint_names[-2:]
    before = node.log().count('dropped joint state')
    for _ in range(5):
        feed.joints(feed.now(), POSE[-2:] + 0.3, names)
        feed.session.spin_for(0.01)
    good = feed.wrench_for(arm.gauges([0.0, 1.0, 0.0, 0.0, 0.0, 0.0]))
    assert force(good) == pytest.approx([0.0, 1.0, 0.0], abs=TOLERANCE)
    assert node.log().count('dropped joint state') == before


def test_no_output_on_stale_joint_states(arm, stamped):
    node, feed = stamped
    feed.wrench_for(arm.gauges([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))
    before = len(feed.out)
    feed.session.spin_for(2 * STALE_TIMEOUT)   # the joint states go stale
    stale_stamps = []

    def warned():
        stamp = feed.now()
        feed.gauges(stamp, arm.gauges([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))
        stale_stamps.append(time_message(stamp))
        feed.session.spin_for(0.05)
        return 'joint states are stale' in node.log()
    feed.session.spin_until(warned, WAIT, 'the stale warning')
    assert not [m for m in feed.out[before:] if m.header.stamp in stale_stamps]

    def stale_reported():
        return any(kv.key == 'stale_inputs' and 'joint_states' in kv.value
                   for d in feed.diagnostics for s in d.status for kv in s.values)
    feed.session.spin_until(stale_reported, WAIT, 'stale joint_states in /diagnostics')


def test_diagnostics_report_rate_drops_and_condition(arm, stamped):
    node, feed = stamped
    feed.gauges(feed.now(), [1.0] * 7)   # names and efforts differ in length: dropped
    seen = {}

    def reported():
        feed.wrench_for(arm.gauges([0.0, 1.0, 0.0, 0.0, 0.0, 0.0]))
        for d in feed.diagnostics:
            values = {kv.key: kv.value for kv in d.status[0].values}
            if float(values.get('rate_hz', 0)) > 0 and int(values.get('dropped', 0)) > 0:
                seen.update(values, name=d.status[0].name)
                return True
        return False
    feed.session.spin_until(reported, WAIT, 'diagnostics of a period with traffic and a drop')
    assert seen['name'] == '/estimator: external wrench'
    assert {'stale_inputs', 'joint_state_age_s', 'processing_p50_ms'} <= set(seen)
    assert any(k.startswith('dropped: ') for k in seen)
    assert 1.0 < float(seen['condition_max']) < 1e3


def test_array_gauges_in_base_axes_with_the_urdf_from_the_topic(arm, tmp_path):
    with Session('probe_array') as session, NodeProcess(
            'nodes.estimator', str(tmp_path / 'estimator.log'),
            {'calibration_file': arm.calibration, 'frame': 'base'}) as node:
        latched = session.node.create_publisher(String, 'robot_description',
                                                ROBOT_DESCRIPTION_QOS)
        latched.publish(String(data=ARM_URDF.read_text()))
        node.wait_for_log('wrench ON the tool', STARTUP)
        feed = Feed(session, arm, 'array')
        push = np.array([0.0, 0.0, 2.0])
        feed.out.clear()
        msg = feed.wrench_for(arm.gauges([*push, 0.0, 0.0, 0.0]))
        assert msg.header.frame_id == 'base_link'
        f_base = arm.ee_rotation() @ push
        assert force(msg) == pytest.approx(f_base, abs=TOLERANCE)
        # In base_link the moment is about the base origin: the push's p_E x f.
        assert moment(msg) == pytest.approx(np.cross(arm.ee_position(), f_base),
                                            abs=TOLERANCE)
        # Arrival time: no stamp in Float64MultiArray.
        assert abs(stamp_seconds(msg.header.stamp) - feed.now()) < WAIT

        def warned():
            feed.pair([1.0] * 7)
            session.spin_for(0.05)
            return 'expected 8 gauge readings, got 7' in node.log()
        count = len(feed.out)
        session.spin_until(warned, WAIT, 'the wrong-length warning')
        session.spin_for(QUIET)
        assert len(feed.out) == count
        assert node.alive()


def test_a_calibration_for_another_robot_is_refused_at_start(arm, tmp_path):
    with NodeProcess('nodes.estimator', str(tmp_path / 'estimator.log'), {
            'calibration_file': arm.calibration, 'urdf_file': str(MIXED_AXES_URDF)}) as node:
        assert node.wait(STARTUP) == 2
        assert 'calibration is for another robot' in node.log()
        assert 'Traceback' not in node.log()


class LockedArm(Arm):
    """
    A 7-DOF arm whose gripper fingers are locked, and whose real links are not the URDF's.

    The oracle calibration carries the real links as identified link_inertials, so the
    estimate is exact only if the node locks the fingers and uses those inertials.
    """

    URDF = ROOT / 'test' / 'data' / 'panda7.urdf'
    POSE = np.array([0.2, -0.5, 0.3, -2.0, 0.4, 1.6, 0.7])

    def __init__(self, folder):
        self.layout = load_layout(ROOT / 'test' / 'data' / 'panda7_sensors.yaml')
        locked = dict(self.layout.locked_joints)
        self.robot = Robot.from_file(self.URDF, locked_joints=locked)
        rng = np.random.default_rng(5)
        real = Robot(perturb_inertials(self.URDF.read_text(), rng), locked_joints=locked)
        self.truth = TruthArm(real, self.layout, [random_sensor(rng) for _ in self.layout.names])
        cal = self.truth.oracle_calibration()
        cal.robot_fingerprint, cal.locked_joints = self.robot.fingerprint, locked
        nominal, links = self.robot.model, []
        for j in range(1, real.model.njoints):
            mine, theirs = nominal.inertias[j], real.model.inertias[j]
            links.append(LinkInertial(
                link=f'link{j}', joint=real.model.names[j], urdf_mass=mine.mass,
                urdf_com=np.array(mine.lever), mass=theirs.mass, com=np.array(theirs.lever),
                mass_std=0.0, com_std=np.zeros(3)))
        cal.link_inertia = LinkInertia('identified', links=links)
        self.calibration = str(folder / 'locked.yaml')
        write_calibration(self.calibration, cal)

    def gauges(self, wrench_ee, q=POSE):
        return super().gauges(wrench_ee, q)


class LockedFeed(Feed):
    """Joint states of the 7-DOF arm's pose: no finger joints."""

    def joints(self, stamp, q=LockedArm.POSE, names=None):
        super().joints(stamp, q, names)


def test_locked_fingers_and_identified_links_are_used(tmp_path):
    arm = LockedArm(tmp_path)
    assert len(arm.robot.joint_names) == 7   # no finger joints in the joint states
    with Session('probe_locked') as session, NodeProcess(
            'nodes.estimator', str(tmp_path / 'estimator.log'), {
                'calibration_file': arm.calibration, 'urdf_file': str(arm.URDF),
                'gauge_type': 'joint_state'}) as node:
        node.wait_for_log('wrench ON the tool', STARTUP)
        feed = LockedFeed(session, arm, 'joint_state')
        msg = feed.wrench_for(arm.gauges([1.0, -2.0, 3.0, 0.1, 0.0, -0.2]))
        assert msg.header.frame_id == 'panda_hand_tcp'
        assert force(msg) == pytest.approx([1.0, -2.0, 3.0], abs=TOLERANCE)
        assert moment(msg) == pytest.approx([0.1, 0.0, -0.2], abs=TOLERANCE)
