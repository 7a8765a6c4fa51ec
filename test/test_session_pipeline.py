"""
The estimator node's whole pipeline without rclpy: a session with changes replays exactly.

A drifted arm at rest is zeroed, then moves; a payload is set, the filter's cutoff and the
staleness bound change, some gauge samples arrive before their joint state (held). Each
change is made as the node makes it (Pipeline.change / zero, between two messages); a
second pipeline fed the same messages and the recorded SessionRecords (through their text
form, as on ~/session) gives every wrench and filtered wrench to the bit. Requests that
cannot be served say why.
"""
from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest
from torque_calib_ros.core.contact.features import Refusal
from torque_calib_ros.core.contact.lowpass import LowPass
from torque_calib_ros.core.contact.payload import Payload
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.stream import HELD, PUBLISHED
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.core.session.changes import record_of, record_pairs
from torque_calib_ros.core.session.pipeline import Pipeline
from torque_calib_ros.sim import motion
from torque_calib_ros.sim.truth import table1_sensors, TruthArm

RATE = 500.0
STILL = 1.2      # s at rest (drifted gauges) before the arm moves
SECONDS = 2.5


@pytest.fixture(scope='module')
def session():
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    arm = TruthArm(robot, load_layout(SENSORS), table1_sensors(0.01, np.random.default_rng(3)))
    rng = np.random.default_rng(4)
    t = np.arange(int(SECONDS * RATE)) / RATE
    q, v, a = motion.sinusoids(robot, t, 0.8, rng)
    still = t < STILL
    q[still], v[still], a[still] = q[still][0], 0.0, 0.0
    moving = ~still
    q[moving] = q[still][0] + (q[moving] - q[moving][0])
    w = motion.pushes(t, rng)
    w[still] = 0.0
    drift = 30.0 * arm.noise
    z = np.array([arm.readings(q[k], wrench_ee=w[k], velocities=v[k], accelerations=a[k],
                               rng=rng) + drift for k in range(len(t))])
    # Arrival order as DDS gives it: a gauge now and then before its joint state.
    messages = []
    for k in range(len(t)):
        state = ('joint_state', t[k], t[k] + 2e-4, q[k], v[k])
        gauge = ('gauge', t[k], t[k] + 1e-4, z[k], None)
        messages += [gauge, state] if k % 7 == 3 else [state, gauge]
    return robot, arm.oracle_calibration(), messages


def pipeline_of(robot, cal, payload=None):
    return Pipeline(WrenchEstimator(robot, cal, moment_about='frame'), cal,
                    SegmentRule.of(robot), payload=payload, calibration_sha256='abc')


def feed(pipeline, message):
    kind, stamp, arrival, values, velocities = message
    if kind == 'joint_state':
        return pipeline.joint_state(stamp, arrival, values, velocities)
    return pipeline.gauge(values, stamp, arrival)


def live(robot, cal, messages):
    """Run the session as the node does: -> (outputs by stamp, records, zero text)."""
    pipeline = pipeline_of(robot, cal)
    records, outputs, text = [pipeline.record('start')], {}, None
    for message in messages:
        out = feed(pipeline, message)
        if out is not None and out.kind != HELD:
            outputs[out.stamp] = out
        kind, stamp = message[0], message[1]
        if kind != 'gauge':
            continue
        # Each change between two messages, as a service or a parameter callback runs.
        if text is None and stamp >= STILL - 0.05:
            text, record = pipeline.zero(message[2])
            records.append(record)
        elif abs(stamp - 1.6) < 0.5 / RATE:
            records.append(pipeline.change('parameter payload_mass, payload_com',
                                           payload=Payload(0.3, (0.0, 0.02, 0.05))))
        elif abs(stamp - 1.9) < 0.5 / RATE:
            records.append(pipeline.change('parameter filter_cutoff', filter_cutoff=3.0))
        elif abs(stamp - 2.2) < 0.5 / RATE:
            records.append(pipeline.change('parameter stale_timeout', stale_timeout=0.05))
    return outputs, records, text


def test_a_session_with_changes_replays_to_the_bit(session):
    robot, cal, messages = session
    outputs, records, text = live(robot, cal, messages)
    assert text.startswith('zeroed on ') and 'fault monitor re-based' in text
    assert [r.reason.split()[0] for r in records] == ['start', 'zero', 'parameter',
                                                      'parameter', 'parameter']
    # Through their text form, as the node publishes them on ~/session.
    recorded = [record_of(record_pairs(r)) for r in records]
    assert recorded == records
    replay = pipeline_of(robot, cal)
    for record in recorded:
        replay.schedule(record)
    replayed = {}
    for message in messages:
        out = feed(replay, message)
        if out is not None and out.kind != HELD:
            replayed[out.stamp] = out
    assert replayed.keys() == outputs.keys()
    published = [s for s, o in outputs.items() if o.kind == PUBLISHED]
    # Drifted, the gauges disagree and are withheld; zeroed, every sample is published.
    assert all(o.kind == PUBLISHED for s, o in outputs.items() if s >= STILL)
    assert len(published) > 0.5 * len(outputs)
    for stamp, out in outputs.items():
        again = replayed[stamp]
        assert again.kind == out.kind, stamp
        if out.kind == PUBLISHED:
            assert np.array_equal(again.estimate.wrench, out.estimate.wrench), stamp
            assert np.array_equal(again.filtered, out.filtered), stamp
    # Without the records the same inputs give other wrenches: the check can fail.
    plain, differ = pipeline_of(robot, cal), 0
    for message in messages:
        out = feed(plain, message)
        if out is not None and out.kind != HELD and out.stamp >= STILL:
            same = out.kind == PUBLISHED and np.array_equal(
                out.estimate.wrench, outputs[out.stamp].estimate.wrench)
            differ += not same
    assert differ == sum(s >= STILL for s in outputs)


def test_the_zero_takes_the_drift_out(session):
    robot, cal, messages = session
    outputs, records, _ = live(robot, cal, messages)
    zero = np.array(records[1].state.zero_offsets)
    # The drift was 30 noise sigma on every gauge; the zero finds it to a few sigma.
    noise = pipeline_of(robot, cal).estimator.gauge_noise
    assert np.all(np.abs(zero / noise - 30.0) < 3.0), zero / noise
    # At rest after the zero (before the move) the wrench is noise again.
    rest = [o.estimate.wrench[:3] for s, o in outputs.items()
            if STILL - 0.05 < s < STILL and o.kind == PUBLISHED]
    assert rest and np.abs(np.mean(rest, axis=0)).max() < 0.2


def test_the_filtered_output_is_the_low_pass_of_the_published_wrench(session):
    robot, cal, messages = session
    pipeline = pipeline_of(robot, cal)
    oracle = LowPass(pipeline.settings.contact.filter_cutoff,
                     pipeline.settings.stream.stale_timeout)
    checked = 0
    # Withheld while drifted: the gap restarts the filter, in the oracle too.
    for message in messages:
        out = feed(pipeline, message)
        if out is not None and out.kind == PUBLISHED:
            expected = oracle.update(out.stamp, out.estimate.wrench)
            assert np.array_equal(out.filtered, expected)
            checked += 1
    assert checked > 300


def test_requests_that_cannot_be_served_say_why(session):
    robot, cal, messages = session
    pipeline = pipeline_of(robot, cal)
    with pytest.raises(Refusal, match='no paired joint state and gauge sample'):
        pipeline.zero(0.0)
    for message in messages[:40]:
        feed(pipeline, message)
    with pytest.raises(Refusal, match='still for only .* zero_window is 0.5 s'):
        pipeline.zero(messages[39][2])
    with pytest.raises(Refusal, match='the inputs are stale: the last paired sample is '):
        pipeline.zero(messages[39][2] + 1.0)
    with pytest.raises(Refusal, match='only 0 still periods seen|only 1 still periods'):
        pipeline.identify_payload(messages[39][2])
    moving = [m for m in messages if m[1] > STILL + 0.3]
    for message in moving[:200]:
        feed(pipeline, message)
    with pytest.raises(Refusal, match=r'the arm is moving \('):
        pipeline.zero(moving[199][2])


def test_a_broken_record_is_one_line():
    from torque_calib_ros.core.errors import InputError
    with pytest.raises(InputError, match='session record without after_stamp'):
        record_of([('reason', 'x')])
    with pytest.raises(InputError, match='settings.contact.filter_cutoff = .abc. is not a '
                                         'float'):
        record_of([('after_stamp', 'none'), ('settings.contact.filter_cutoff', 'abc')])
