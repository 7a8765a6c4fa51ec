"""core.pairing: each gauge sample with the nearest joint state, or none."""
from conftest import ARM_URDF, SENSORS
import numpy as np
import pytest

from torque_calib_ros.core.calibration.capture import AutoCapture, PairedCapture
from torque_calib_ros.core.errors import MessageError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.pairing import JointSample, PairingBuffer, STALL_SPAN
from torque_calib_ros.core.estimation.stream import StreamEstimate
from torque_calib_ros.core.model.joint_motion import CAUSAL_BANDWIDTH
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.sim.truth import table1_sensors, TruthArm

pytestmark = pytest.mark.ros


def sample(stamp, arrival, q=(0.0, 0.0)):
    return JointSample(stamp, arrival, list(q))


def test_pairing_by_stamp_picks_the_nearest_joint_state():
    buffer = PairingBuffer(max_sync_error=0.01)
    for k in range(10):
        buffer.add(sample(stamp=100.0 + 0.002 * k, arrival=5.0 + 0.002 * k, q=(k, 0)))
    assert buffer.pair(100.0071, arrival=999.0).positions == [4, 0]   # stamps, not arrival
    assert buffer.pair(None, arrival=5.0109).positions == [5, 0]      # arrival without stamp


def test_pairing_refuses_pairs_further_apart_than_max_sync_error():
    buffer = PairingBuffer(max_sync_error=0.01)
    buffer.add(sample(stamp=100.0, arrival=5.0))
    with pytest.raises(MessageError, match='nearest 0.020 s away') as e:
        buffer.pair(100.02, arrival=5.0)
    assert e.value.kind == 'out of sync'


def test_pairing_without_joint_states_and_with_stale_ones():
    buffer = PairingBuffer(max_sync_error=10.0, stale_timeout=0.1)
    with pytest.raises(MessageError, match='no joint state received yet'):
        buffer.pair(None, arrival=1.0)
    buffer.add(sample(stamp=1.0, arrival=1.0))
    assert buffer.pair(None, arrival=1.05) is buffer.latest
    with pytest.raises(MessageError, match='stale') as e:
        buffer.pair(None, arrival=1.2)
    assert e.value.kind == 'stale joint states'


def test_ring_keeps_only_the_last_joint_states():
    buffer = PairingBuffer(max_sync_error=1.0, capacity=4)
    for k in range(10):
        buffer.add(sample(stamp=float(k), arrival=float(k), q=(k, 0)))
    with pytest.raises(MessageError, match='nearest 2.000 s away'):
        buffer.pair(4.0, arrival=9.0)   # 4 fell out of the ring; 6 is 2 s away
    assert buffer.pair(6.2, arrival=9.0).positions == [6, 0]


def test_a_gauge_sample_ahead_of_its_joint_state_waits_for_it():
    buffer = PairingBuffer(max_sync_error=0.001)
    buffer.add(sample(stamp=1.000, arrival=1.0, q=(1, 0)))
    try:
        buffer.pair(1.010, arrival=1.0)
    except MessageError as e:
        assert buffer.hold('gauge item', 1.010, e)
        assert not buffer.hold('second item', 1.011, e)   # one at a time
    assert buffer.add(sample(stamp=1.010, arrival=1.001, q=(2, 0))) == 'gauge item'
    assert buffer.pair(1.010, arrival=1.0).positions == [2, 0]
    assert buffer.add(sample(stamp=1.012, arrival=1.002)) is None


def test_gauges_older_than_every_joint_state_are_not_held():
    buffer = PairingBuffer(max_sync_error=0.001)
    buffer.add(sample(stamp=1.0, arrival=1.0))
    error = MessageError('out of sync', 'x')
    assert not buffer.hold('item', 0.5, error)
    assert not buffer.hold('item', None, error)                # no stamp: nothing to wait for
    assert not buffer.hold('item', 2.0, MessageError('stale joint states', 'x'))


def positions_at(buffer, gauge_stamp, joint):
    state, interpolated = buffer.joint_at(gauge_stamp, joint)
    return list(state.positions), interpolated


def test_positions_between_two_joint_states_are_interpolated():
    buffer = PairingBuffer(max_sync_error=0.01)
    for k in range(5):
        buffer.add(sample(stamp=100.0 + 0.002 * k, arrival=5.0, q=(0.01 * k, -0.02 * k)))
    joint = buffer.pair(100.0051, arrival=5.0)
    positions, interpolated = positions_at(buffer, 100.0051, joint)
    assert interpolated and positions == pytest.approx([0.0255, -0.051])
    exact = buffer.pair(100.004, arrival=5.0)
    assert positions_at(buffer, 100.004, exact) == ([0.02, -0.04], True)
    # Newer than every joint state: the nearest, and not of the gauge's instant.
    newest = buffer.pair(100.0095, arrival=5.0)
    assert positions_at(buffer, 100.0095, newest) == ([0.04, -0.08], False)


def test_velocities_and_accelerations_are_interpolated_with_the_positions():
    buffer = PairingBuffer(max_sync_error=0.01)
    for k in range(3):
        buffer.add(JointSample(100.0 + 0.002 * k, 5.0, [0.01 * k], [0.5 * k], [-2.0 * k]))
    state, interpolated = buffer.joint_at(100.003, buffer.pair(100.003, arrival=5.0))
    assert interpolated and state.stamp == 100.003
    assert state.velocities == pytest.approx([0.75])
    assert state.accelerations == pytest.approx([-3.0])
    without = PairingBuffer(max_sync_error=0.01)   # positions only: nothing made up
    for k in range(2):
        without.add(sample(stamp=100.0 + 0.002 * k, arrival=5.0, q=(0.01 * k,)))
    state, _ = without.joint_at(100.001, without.pair(100.001, arrival=5.0))
    assert state.velocities is None and state.accelerations is None


def test_no_interpolation_across_a_large_step_or_gap():
    buffer = PairingBuffer(max_sync_error=0.01)
    buffer.add(sample(stamp=100.0, arrival=5.0, q=(3.1, 0.0)))
    buffer.add(sample(stamp=100.002, arrival=5.0, q=(-3.1, 0.0)))   # a continuous joint wraps
    joint = buffer.pair(100.0012, arrival=5.0)
    assert positions_at(buffer, 100.0012, joint) == ([-3.1, 0.0], False)
    buffer.add(sample(stamp=100.02, arrival=5.0, q=(-3.1, 0.0)))
    joint = buffer.pair(100.011, arrival=5.0)
    assert positions_at(buffer, 100.011, joint)[1] is False


def test_ring_grows_to_span_max_sync_error_and_a_stall_at_the_rate_in_use():
    """At 3 kHz the first 64 joint states span 21 ms: not enough behind a 20 ms stall."""
    buffer = PairingBuffer(max_sync_error=0.01)
    rate, count = 3000.0, 3000
    for k in range(count):
        buffer.add(sample(stamp=k / rate, arrival=k / rate, q=(k, 0)))
    behind = count - 1 - int((0.01 + STALL_SPAN) * rate) + 1
    assert buffer.pair(behind / rate, arrival=(count - 1) / rate).positions == [behind, 0]


def test_the_calibrate_side_pairs_as_the_estimators_stream():
    """
    The calibrate node's pairing (PairedCapture, fit --bag's too) is the estimator stream's.

    Joints moving at constant speeds, joint states every 8 ms and gauges 3 ms after each:
    half arrive before the joint state after them (held for it), half after; both sides
    give the positions interpolated to each gauge's stamp, exact for linear motion.
    """
    robot = Robot.from_file(ARM_URDF)
    arm = TruthArm(robot, load_layout(SENSORS), table1_sensors())
    rule = SegmentRule.of(robot)
    stream = StreamEstimate(WrenchEstimator(robot, arm.oracle_calibration()), None, rule,
                            CAUSAL_BANDWIDTH, PairingBuffer(0.01, 0.1), 0.002)
    calibrate = PairedCapture(AutoCapture(0.01, 0.5, 0.3, rule), PairingBuffer(0.01))
    start, speed = np.full(6, 0.3), np.array([0.2, -0.1, 0.05, 0.0, 0.3, -0.2])

    def pose(t):
        return start + speed * (t - 1.0)
    events = []   # (arrival, 'joint' or 'gauge', stamp)
    for k in range(60):
        t = 1.0 + 0.008 * k
        events.append((t, 'joint', t))
        events.append((t + (0.003 if k % 2 else 0.009), 'gauge', t + 0.003))
    events.sort()
    readings = np.zeros(len(arm.oracle_calibration().sensors))
    from_stream, from_calibrate = {}, {}
    for arrival, kind, stamp in events:
        if kind == 'joint':
            out = stream.joint_state(stamp, arrival, pose(stamp), speed)
            held = calibrate.joint_state(arrival, stamp, pose(stamp), speed)
            found = [] if held is None else [(held[1], calibrate.gauge(*held, may_hold=False))]
        else:
            out = stream.pair(readings, stamp, arrival)
            found = [(stamp, calibrate.gauge(readings, stamp, arrival))]
        if getattr(out, 'state', None) is not None:
            from_stream[out.stamp] = np.asarray(out.state.positions)
        from_calibrate.update((s, np.asarray(j.positions)) for s, j in found if j is not None)
    assert sorted(from_stream) == sorted(from_calibrate)
    assert len(from_stream) == 59       # the last gauge waits for a joint state to come
    for stamp, positions in from_calibrate.items():
        np.testing.assert_array_equal(positions, from_stream[stamp])
        np.testing.assert_allclose(positions, pose(stamp), rtol=0, atol=1e-12)
    # A repeated gauge stamp is dropped on both sides (the stream's stamp order).
    last = max(from_calibrate)
    with pytest.raises(MessageError, match='repeats the last one used'):
        calibrate.gauge(readings, last, last + 0.008)
