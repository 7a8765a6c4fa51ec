"""ros_io without DDS: message parsing, name matching, pairing, drop counting, parameters."""
import math
import re

from builtin_interfaces.msg import Time
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from torque_calib_ros import ros_io
from torque_calib_ros.core.errors import InputError

pytestmark = pytest.mark.ros

SENSORS = ['s1', 's2', 's3']
JOINTS = ['a', 'b']


def joint_state(names, values, field='position', stamp=None):
    msg = JointState(name=names)
    setattr(msg, field, values)
    if stamp is not None:
        msg.header.stamp = ros_io.time_message(stamp)
    return msg


def sample(stamp, arrival, q=(0.0, 0.0)):
    return ros_io.JointSample(stamp, arrival, list(q))


def test_array_gauges_in_sensor_order():
    reader = ros_io.GaugeReader(SENSORS, 'array')
    assert reader.message_type is Float64MultiArray
    assert reader.read(Float64MultiArray(data=[1.0, 2.0, 3.0])) == ([1.0, 2.0, 3.0], None)


@pytest.mark.parametrize('data, kind, words', [
    ([1.0, 2.0], 'wrong length', 'expected 3 gauge readings, got 2'),
    ([1.0, math.nan, 3.0], 'non-finite', 'NaN or inf (s2)'),
    ([math.inf, 2.0, -math.inf], 'non-finite', 's1, s3'),
])
def test_bad_array_gauges_say_why(data, kind, words):
    with pytest.raises(ros_io.MessageError, match=re.escape(words)) as e:
        ros_io.GaugeReader(SENSORS, 'array').read(Float64MultiArray(data=data))
    assert e.value.kind == kind


def test_joint_state_gauges_matched_by_name_with_their_stamp():
    reader = ros_io.GaugeReader(SENSORS, 'joint_state')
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
    with pytest.raises(ros_io.MessageError, match=words) as e:
        ros_io.GaugeReader(SENSORS, 'joint_state').read(joint_state(names, efforts, 'effort'))
    assert e.value.kind == kind


def test_unknown_gauge_type_is_a_user_error():
    with pytest.raises(InputError, match='gauge_type must be one of array, joint_state'):
        ros_io.GaugeReader(SENSORS, 'float')


def test_joint_states_by_name_extra_joints_ignored():
    reader = ros_io.JointStateReader(JOINTS)
    msg = joint_state(['gripper', 'b', 'a'], [9.0, 2.0, 1.0])
    msg.velocity = [0.0, 0.2, 0.1]
    assert reader.read(msg) == ([1.0, 2.0], [0.1, 0.2])
    assert reader.read(joint_state(JOINTS, [1.0, 2.0])) == ([1.0, 2.0], None)


def test_joint_states_missing_joint_reported():
    with pytest.raises(ros_io.MessageError, match='joints missing: b') as e:
        ros_io.JointStateReader(JOINTS).read(joint_state(['a'], [1.0]))
    assert e.value.kind == 'missing names'


def test_non_finite_velocities_are_ignored_not_fatal():
    msg = joint_state(JOINTS, [1.0, 2.0])
    msg.velocity = [math.nan, 0.0]
    assert ros_io.JointStateReader(JOINTS).read(msg) == ([1.0, 2.0], None)


def test_pairing_by_stamp_picks_the_nearest_joint_state():
    buffer = ros_io.PairingBuffer(max_sync_error=0.01)
    for k in range(10):
        buffer.add(sample(stamp=100.0 + 0.002 * k, arrival=5.0 + 0.002 * k, q=(k, 0)))
    assert buffer.pair(100.0071, arrival=999.0).positions == [4, 0]   # stamps, not arrival
    assert buffer.pair(None, arrival=5.0109).positions == [5, 0]      # arrival without stamp


def test_pairing_refuses_pairs_further_apart_than_max_sync_error():
    buffer = ros_io.PairingBuffer(max_sync_error=0.01)
    buffer.add(sample(stamp=100.0, arrival=5.0))
    with pytest.raises(ros_io.MessageError, match='nearest 0.020 s away') as e:
        buffer.pair(100.02, arrival=5.0)
    assert e.value.kind == 'out of sync'


def test_pairing_without_joint_states_and_with_stale_ones():
    buffer = ros_io.PairingBuffer(max_sync_error=10.0, stale_timeout=0.1)
    with pytest.raises(ros_io.MessageError, match='no joint state received yet'):
        buffer.pair(None, arrival=1.0)
    buffer.add(sample(stamp=1.0, arrival=1.0))
    assert buffer.pair(None, arrival=1.05) is buffer.latest
    with pytest.raises(ros_io.MessageError, match='stale') as e:
        buffer.pair(None, arrival=1.2)
    assert e.value.kind == 'stale joint states'


def test_ring_keeps_only_the_last_joint_states():
    buffer = ros_io.PairingBuffer(max_sync_error=1.0, capacity=4)
    for k in range(10):
        buffer.add(sample(stamp=float(k), arrival=float(k), q=(k, 0)))
    with pytest.raises(ros_io.MessageError, match='nearest 2.000 s away'):
        buffer.pair(4.0, arrival=9.0)   # 4 fell out of the ring; 6 is 2 s away
    assert buffer.pair(6.2, arrival=9.0).positions == [6, 0]


def test_a_gauge_sample_ahead_of_its_joint_state_waits_for_it():
    buffer = ros_io.PairingBuffer(max_sync_error=0.001)
    buffer.add(sample(stamp=1.000, arrival=1.0, q=(1, 0)))
    try:
        buffer.pair(1.010, arrival=1.0)
    except ros_io.MessageError as e:
        assert buffer.hold('gauge item', 1.010, e)
        assert not buffer.hold('second item', 1.011, e)   # one at a time
    assert buffer.add(sample(stamp=1.010, arrival=1.001, q=(2, 0))) == 'gauge item'
    assert buffer.pair(1.010, arrival=1.0).positions == [2, 0]
    assert buffer.add(sample(stamp=1.012, arrival=1.002)) is None


def test_gauges_older_than_every_joint_state_are_not_held():
    buffer = ros_io.PairingBuffer(max_sync_error=0.001)
    buffer.add(sample(stamp=1.0, arrival=1.0))
    error = ros_io.MessageError('out of sync', 'x')
    assert not buffer.hold('item', 0.5, error)
    assert not buffer.hold('item', None, error)                # no stamp: nothing to wait for
    assert not buffer.hold('item', 2.0, ros_io.MessageError('stale joint states', 'x'))


def test_drops_counted_per_kind_and_warned_once_per_period():
    drops = ros_io.DropCounter(period=2.0)
    assert drops.drop('wrong length', now=0.0)
    assert not drops.drop('wrong length', now=1.0)
    assert drops.drop('non-finite', now=1.0)        # another kind is not hidden
    assert drops.drop('wrong length', now=2.5)
    assert drops.counts == {'wrong length': 3, 'non-finite': 1}
    assert drops.total() == 4


def test_stamps_round_trip_and_zero_means_unset():
    assert ros_io.stamp_seconds(ros_io.time_message(1234.5678)) == pytest.approx(1234.5678)
    assert ros_io.stamp_seconds(Time()) is None


def test_parameter_descriptors_carry_ranges_and_read_only():
    spec = ros_io.ParameterSpec('rate', 500.0, 'rate [Hz].', limits=(1.0, 5000.0))
    d = spec.descriptor()
    assert d.read_only and d.floating_point_range[0].to_value == 5000.0
    count = ros_io.ParameterSpec('n', 3, 'count.', read_only=False, limits=(1, 10)).descriptor()
    assert not count.read_only and count.integer_range[0].from_value == 1
    assert 'changeable at run time' in ros_io.parameters_help([
        ros_io.ParameterSpec('load_mass', 0.0, 'kg.', read_only=False)])


def test_urdf_from_parameters(tmp_path):
    assert ros_io.urdf_from_parameters('', '') is None
    assert ros_io.urdf_from_parameters('<robot/>', '') == '<robot/>'
    path = tmp_path / 'r.urdf'
    path.write_text('<robot name="r"/>')
    assert ros_io.urdf_from_parameters('', str(path)) == '<robot name="r"/>'
    with pytest.raises(InputError, match='not both'):
        ros_io.urdf_from_parameters('<robot/>', str(path))
    with pytest.raises(InputError, match='cannot read urdf_file'):
        ros_io.urdf_from_parameters('', str(tmp_path / 'missing.urdf'))


def test_bundled_files_are_found():
    assert ros_io.bundled_file('urdf', 'arm6.urdf').endswith('arm6.urdf')
    with open(ros_io.bundled_file('config', 'sensors.yaml'), encoding='utf-8') as f:
        assert 'ee_frame' in f.read()
