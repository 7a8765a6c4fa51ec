"""
The estimator's real-arm features over DDS: QoS, ~/payload, identification, refusals.

The oracle calibration, fed at 100 Hz; the figures at 500 Hz with a fitted calibration are
in test_tools_real_arm.py.
"""
import math
import re

from conftest import ARM_URDF, SENSORS
from geometry_msgs.msg import InertiaStamped, WrenchStamped
import pytest
from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, ReliabilityPolicy

from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.harness.arm_feed import ArmFeed, push_steps, SimulatedArm, still_steps
from torque_calib_ros.nodes.plumbing.qos import LATCHED_QOS
from torque_calib_ros.sim.routine import Hold
from torque_calib_ros.tools.demo.processes import NodeProcess, Session

pytestmark = pytest.mark.ros

STARTUP = 30.0
WAIT = 10.0
PAYLOAD = (0.25, [0.01, 0.02, 0.03])


@pytest.fixture(scope='module')
def running(tmp_path_factory):
    """Start an estimator with the oracle calibration and a payload set, fed at 100 Hz."""
    folder = tmp_path_factory.mktemp('contact')
    arm = SimulatedArm(ARM_URDF, SENSORS)
    calibration = str(folder / 'oracle.yaml')
    write_calibration(calibration, arm.truth.oracle_calibration())
    with NodeProcess('nodes.estimator', str(folder / 'estimator.log'), {
            'calibration_file': calibration, 'urdf_file': str(ARM_URDF),
            # ArmFeed's gauges carry the links' weight only (see harness/real_arm.py).
            'gauge_type': 'joint_state', 'dynamics': 'static', 'payload_mass': PAYLOAD[0],
            'payload_com': PAYLOAD[1],
            'qos_overrides./ee_wrench_filtered.publisher.reliability': 'best_effort'}) as node, \
            Session('probe_contact') as session:
        node.wait_for_log('wrench ON the tool', STARTUP)
        feed = ArmFeed(session, arm, rate=100.0)
        feed.wait_for_estimator(STARTUP)
        feed.payload = (PAYLOAD[0], tuple(PAYLOAD[1]))
        yield node, feed


def test_a_default_and_a_best_effort_subscriber_both_receive_every_ee_wrench(running):
    node, feed = running
    session = feed.session
    default, best_effort = [], []
    # The everyday subscriptions a user, RViz or a controller would write.
    session.node.create_subscription(WrenchStamped, 'ee_wrench', default.append, 10)
    session.node.create_subscription(WrenchStamped, 'ee_wrench', best_effort.append,
                                     qos_profile_sensor_data)
    session.spin_until(lambda: len(session.node.get_subscriptions_info_by_topic(
        '/ee_wrench')) >= 4, WAIT, 'the subscriptions')
    before = feed.published(WAIT)
    played = feed.play(push_steps(feed.arm.poses(3), 0.3, 0.7, 5.0, feed.arm.rng), 60.0)
    published = feed.published(WAIT, after=max(played.sent)) - before
    assert published >= 0.95 * played.ticks
    assert len(default) == len(best_effort) == published
    assert {m.header.frame_id for m in default} == {'tool0'}
    # The payload (2.5 N) is compensated: the oracle calibration leaves the gauge noise.
    # Force RMS (per axis): 0.2 N of |F_err| RMS, exactly.
    assert played.force_rms() < 0.2 / math.sqrt(3)


def test_publishers_are_reliable_keep_last_and_take_qos_overrides(running):
    node, feed = running
    info = {topic: feed.session.node.get_publishers_info_by_topic(topic)[0].qos_profile
            for topic in ('/ee_wrench', '/ee_wrench_filtered', '/estimator/payload')}
    assert info['/ee_wrench'].reliability == ReliabilityPolicy.RELIABLE
    assert info['/ee_wrench'].durability == DurabilityPolicy.VOLATILE
    # Discovery does not carry history and depth: the override parameters say them.
    overrides = [f'qos_overrides./ee_wrench.publisher.{p}' for p in ('history', 'depth')]
    assert feed.get_parameters(*overrides) == ['keep_last', 10]
    assert info['/ee_wrench_filtered'].reliability == ReliabilityPolicy.BEST_EFFORT
    assert info['/estimator/payload'].durability == DurabilityPolicy.TRANSIENT_LOCAL


def test_payload_topic_gives_a_late_subscriber_the_payload_in_force(running):
    node, feed = running
    session = feed.session
    heard = []
    session.node.create_subscription(InertiaStamped, '/estimator/payload', heard.append,
                                     LATCHED_QOS)
    session.spin_until(lambda: heard, WAIT, 'the latched payload')
    assert heard[-1].header.frame_id == 'tool0'
    assert heard[-1].inertia.m == PAYLOAD[0]
    c = heard[-1].inertia.com
    assert [c.x, c.y, c.z] == PAYLOAD[1]
    # One set_parameters call changes both; ~/payload follows.
    results = feed.set_parameters(payload_mass=0.5, payload_com=[0.0, 0.0, 0.1])
    assert all(r.successful for r in results)
    session.spin_until(lambda: heard[-1].inertia.m == 0.5, WAIT, 'the new payload')
    assert heard[-1].inertia.com.z == 0.1
    feed.set_parameters(payload_mass=PAYLOAD[0], payload_com=PAYLOAD[1])


@pytest.mark.parametrize('values, reason', [
    ({'payload_mass': -1.0}, 'payload_mass out of range'),
    ({'payload_com': [0.0, 0.1]}, 'payload_com must be 3 finite numbers [x, y, z] in m'),
    ({'payload_com': [float('nan'), 0.0, 0.0]}, 'got [nan, 0.0, 0.0]'),
    ({'payload_mass': 'heavy'}, 'Wrong parameter type'),
    ({'filter_cutoff': 0.0}, 'filter_cutoff out of range'),
])
def test_bad_payload_parameters_are_refused_with_the_reason(running, values, reason):
    node, feed = running
    result = feed.set_parameters(**values)[0]
    assert not result.successful and reason in result.reason
    assert feed.get_parameters('payload_mass', 'payload_com') == [PAYLOAD[0], PAYLOAD[1]]
    assert node.alive()


def test_identify_without_applying_leaves_the_payload_parameters(running):
    node, feed = running
    assert feed.set_parameters(apply_identified_payload=False)[0].successful
    # As many poses as identify_periods: the still periods of the pushes before had contact.
    steps = still_steps(feed.arm.poses(8), 0.3, 0.7)
    feed.start(steps + [Hold(2.0)])
    feed.wait_until(8 * 1.0, 60.0)
    answer = feed.call('identify_payload')
    feed.finish(60.0)
    assert answer.success, answer.message
    mass = float(re.match(r'mass (\S+) \+- ', answer.message).group(1))
    assert mass == pytest.approx(PAYLOAD[0], rel=0.02)
    assert answer.message.endswith('not applied (apply_identified_payload is false)')
    assert feed.get_parameters('payload_mass', 'payload_com') == [PAYLOAD[0], PAYLOAD[1]]
    feed.set_parameters(apply_identified_payload=True)


def test_identify_and_zero_after_held_poses_reached_by_jumps(running):
    """A rig that reports the next pose at once, velocities zero: 8 poses, 8 still periods."""
    node, feed = running
    assert feed.set_parameters(apply_identified_payload=False)[0].successful
    steps = still_steps(feed.arm.poses(8), 0.0, 1.0)   # a move of no time: a jump
    feed.start(steps + [Hold(2.0)])
    feed.wait_until(8 * 1.0, 60.0)
    answer = feed.call('identify_payload')
    zero = feed.call('zero')
    feed.finish(60.0)
    assert answer.success, answer.message
    mass = float(re.match(r'mass (\S+) \+- ', answer.message).group(1))
    assert mass == pytest.approx(PAYLOAD[0], rel=0.02)
    assert zero.success and zero.message.startswith('zeroed on'), zero.message
    feed.set_parameters(apply_identified_payload=True)


def test_services_refuse_on_stale_inputs(running):
    node, feed = running
    feed.session.spin_for(0.3)   # nothing published: the inputs go stale
    assert 'refused: the inputs are stale' in feed.call('zero').message
    assert 'refused: the inputs are stale' in feed.call('identify_payload').message
    assert 'Traceback' not in node.log()
