"""nodes.messages without DDS: gauge and joint-state messages into arrays, or why not."""
import math
import re

import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from torque_calib_ros.core.errors import InputError, MessageError
from torque_calib_ros.nodes.plumbing.messages import GaugeReader, JointStateReader
from torque_calib_ros.nodes.plumbing.stamps import time_message

pytestmark = pytest.mark.ros

SENSORS = ['s1', 's2', 's3']
JOINTS = ['a', 'b']


def joint_state(names, values, field='position', stamp=None):
    msg = JointState(name=names)
    setattr(msg, field, values)
    if stamp is not None:
        msg.header.stamp = time_message(stamp)
    return msg


def test_array_gauges_in_sensor_order():
    reader = GaugeReader(SENSORS, 'array')
    assert reader.message_type is Float64MultiArray
    assert reader.read(Float64MultiArray(data=[1.0, 2.0, 3.0])) == ([1.0, 2.0, 3.0], None)


@pytest.mark.parametrize('data, kind, words', [
    ([1.0, 2.0], 'wrong length', 'expected 3 gauge readings, got 2'),
    ([1.0, math.nan, 3.0], 'non-finite', 'NaN or inf (s2)'),
    ([math.inf, 2.0, -math.inf], 'non-finite', 's1, s3'),
])
def test_bad_array_gauges_say_why(data, kind, words):
    with pytest.raises(MessageError, match=re.escape(words)) as e:
        GaugeReader(SENSORS, 'array').read(Float64MultiArray(data=data))
    assert e.value.kind == kind


def test_joint_state_gauges_matched_by_name_with_their_stamp():
    reader = GaugeReader(SENSORS, 'joint_state')
    msg = joint_state(['s3', 's1', 's2'], [3.0, 1.0, 2.0], 'effort', stamp=12.5)
    readings, stamp = reader.read(msg)
    assert readings == [1.0, 2.0, 3.0]
    assert stamp == pytest.approx(12.5)
    assert reader.read(joint_state(SENSORS, [1.0, 2.0, 3.0], 'effort'))[1] is None


@pytest.mark.parametrize('names, efforts, kind, words', [
    (['s1', 's2', 's3', 'x'], [1.0] * 4, 'unknown names', 'unknown sensors x'),
    (['s1', 's2'], [1.0, 2.0], 'missing names', 'sensors missing: s3'),
    (['s1', 's2', 's3'], [1.0, 2.0], 'wrong length', '3 names and 2 efforts'),
    (['s1', 's2', 's3'], [1.0, math.nan, 3.0], 'non-finite', 'NaN or inf'),
])
def test_bad_joint_state_gauges_say_why(names, efforts, kind, words):
    with pytest.raises(MessageError, match=words) as e:
        GaugeReader(SENSORS, 'joint_state').read(joint_state(names, efforts, 'effort'))
    assert e.value.kind == kind


def test_unknown_gauge_type_is_a_user_error():
    with pytest.raises(InputError, match='gauge_type must be one of array, joint_state'):
        GaugeReader(SENSORS, 'float')


def read(reader, msg):
    """-> (positions, velocities) as lists (NaN for an unknown velocity), or None."""
    state = reader.read(msg)
    if state is None:
        return None
    return list(state[0]), None if state[1] is None else list(state[1])


def test_joint_states_by_name_extra_joints_ignored():
    reader = JointStateReader(JOINTS)
    msg = joint_state(['gripper', 'b', 'a'], [9.0, 2.0, 1.0])
    msg.velocity = [0.0, 0.2, 0.1]
    assert read(reader, msg) == ([1.0, 2.0], [0.1, 0.2])
    assert read(reader, joint_state(JOINTS, [1.0, 2.0])) == ([1.0, 2.0], None)


def test_joint_states_missing_joint_reported():
    with pytest.raises(MessageError, match='joints missing: b') as e:
        JointStateReader(JOINTS).read(joint_state(['a'], [1.0]))
    assert e.value.kind == 'missing names'


def test_a_message_of_none_of_the_joints_is_refused_by_name():
    with pytest.raises(MessageError, match="none of the robot's joints") as e:
        JointStateReader(JOINTS).read(joint_state(['gripper'], [0.04]))
    assert e.value.kind == 'missing names'


def test_a_non_finite_velocity_is_unknown_for_that_joint_only():
    msg = joint_state(JOINTS, [1.0, 2.0])
    msg.velocity = [math.nan, 0.5]
    positions, velocities = read(JointStateReader(JOINTS), msg)
    assert positions == [1.0, 2.0]
    assert math.isnan(velocities[0]) and velocities[1] == 0.5
    msg.velocity = [math.nan, math.inf]
    assert read(JointStateReader(JOINTS), msg) == ([1.0, 2.0], None)


def test_two_publishers_share_the_topic_the_larger_drives_the_smaller_is_held():
    """An arm driver (a, b with velocities) and a gripper publisher (g, none) on one topic."""
    reader = JointStateReader(['a', 'b', 'g'])
    arm = joint_state(['a', 'b'], [1.0, 2.0])
    arm.velocity = [0.1, 0.2]
    # Before the gripper's first message its joint is unknown: refused, by name.
    with pytest.raises(MessageError, match='joints missing: g'):
        reader.read(arm)
    # The gripper's message alone makes no state of the arm (its joints would stand still).
    assert read(reader, joint_state(['g'], [0.04])) is None
    positions, velocities = read(reader, arm)
    assert positions == [1.0, 2.0, 0.04]
    assert velocities[:2] == [0.1, 0.2] and math.isnan(velocities[2])
    assert read(reader, joint_state(['g'], [0.03])) is None
    assert reader.states.absorbed == 2
    arm.position = [1.5, 2.5]
    assert read(reader, arm)[0] == [1.5, 2.5, 0.03]
    # Another device's joints only, once the robot's have come: nothing of ours, no drop.
    assert read(reader, joint_state(['finger'], [0.01])) is None
    # A message of every joint drives too.
    assert read(reader, joint_state(['g', 'b', 'a'], [0.0, 3.0, 4.0]))[0] == [4.0, 3.0, 0.0]
