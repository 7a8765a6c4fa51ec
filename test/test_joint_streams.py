"""
/joint_states as real drivers send it, through the estimator node's pipeline (no DDS).

The node's reader (nodes/plumbing/messages.py, the merge of core/model/joint_states.py)
and the stream core (core/estimation/stream.py), fed a moving arm at 1 kHz with measured
velocities: one message in 100 without velocities, one in 50 whose stamp repeats the last,
a gripper publishing its own joint at 50 Hz, and a continuous wrist wrapping at +-pi. Each
is held to the clean stream's force error; the wrapped wrist to the unwrapped one, through
`estimate` (zero-phase and --causal) too. The same over DDS: test_nodes_joint_streams.py.
"""
import io

from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest
from torque_calib_ros.core.errors import MessageError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.inputs import JointStateReader
from torque_calib_ros.core.estimation.stream import PUBLISHED
from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.model.joint_motion import CAUSAL_BANDWIDTH, joint_motion
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.sim.truth import table1_sensors, TruthArm
from torque_calib_ros.tools.cli import main
from torque_calib_ros.tools.replay import pipeline_of
from user_inputs import driver_messages, force_rms, smooth_run, wrapped

RATE = 1000.0          # Hz, the core-pipeline case
SECONDS = 2.0
PEAK_SPEED = 1.5       # rad/s
WORSE = 1.25           # at most this times the clean stream's force error
PUBLISHED_SHARE = 0.9


def truth_arm(urdf):
    robot = Robot.from_file(urdf, gravity=TILTED_GRAVITY)
    layout = load_layout(SENSORS)
    return robot, TruthArm(robot, layout, table1_sensors(0.01, np.random.default_rng(3)))


@pytest.fixture(scope='module')
def moving():
    robot, arm = truth_arm(ARM_URDF)
    stream = smooth_run(arm, SECONDS, RATE, np.random.default_rng(21), PEAK_SPEED)
    return robot, arm, stream


def node_pipeline(robot, calibration, messages):
    """-> (stamp -> published wrench, the stream): the node's reader and stream core."""
    reader = JointStateReader(robot.joint_names, robot)
    stream = pipeline_of(WrenchEstimator(robot, calibration), calibration, robot,
                         CAUSAL_BANDWIDTH)
    published = {}
    for kind, stamp, payload in messages:
        if kind == 'joint_state':
            try:
                state = reader.read(payload)
            except MessageError:
                continue
            out = None if state is None else stream.joint_state(stamp, stamp, *state)
        else:
            out = stream.gauge(np.asarray(payload, dtype=float), stamp, stamp)
        if out is not None and out.kind == PUBLISHED:
            published[out.stamp] = out.estimate.wrench
    return published, stream


def error_of(published, stream):
    """Force RMS [N] of the published wrenches against the truth, and the share published."""
    rows = [k for k, t in enumerate(stream.stamps) if float(t) in published]
    estimated = np.array([published[float(stream.stamps[k])] for k in rows])
    return force_rms(estimated, stream.wrenches[rows]), len(rows) / len(stream.stamps)


@pytest.mark.parametrize('fault', [
    {'no_velocity_every': 100},
    {'repeat_stamp_every': 50},
    {'gripper_rate': 50.0},
    {'no_velocity_every': 100, 'repeat_stamp_every': 50, 'gripper_rate': 50.0},
])
def test_what_drivers_send_costs_no_accuracy(moving, fault):
    robot, arm, stream = moving
    cal = arm.oracle_calibration()
    clean, clean_share = error_of(*node_pipeline(
        robot, cal, driver_messages(stream, robot.joint_names))[:1], stream)
    published, pipeline = node_pipeline(robot, cal,
                                        driver_messages(stream, robot.joint_names, **fault))
    rms, share = error_of(published, stream)
    assert clean < 0.3 and clean_share > 0.99
    assert rms <= WORSE * clean, (rms, clean)
    assert share >= PUBLISHED_SHARE
    segments = pipeline.stream.segments
    # No false segment: a repeated stamp is a stale read, dropped and counted.
    assert segments.jumps == segments.gaps == 0
    if 'repeat_stamp_every' in fault:
        assert segments.repeated == len(stream.stamps) // fault['repeat_stamp_every'] - 1


def test_a_state_without_velocities_bridges_the_measured_ones(moving):
    """The velocities and accelerations stay those of the clean stream (no restart)."""
    robot, arm, stream = moving
    cal = arm.oracle_calibration()
    runs = []
    for every in (0, 100):
        _, pipeline = node_pipeline(robot, cal, driver_messages(
            stream, robot.joint_names, no_velocity_every=every))
        runs.append(pipeline)
    # The last state's motion, 2 s in, after 19 states without velocities.
    clean, bridged = (r.stream.motion for r in runs)
    assert np.abs(bridged.velocities - clean.velocities).max() < 1e-3
    assert np.abs(bridged.accelerations - clean.accelerations).max() < 0.05


@pytest.fixture(scope='module')
def continuous(tmp_path_factory):
    """Make the bundled arm with a continuous wrist (wrist_3) swaying through +-pi."""
    folder = tmp_path_factory.mktemp('continuous')
    urdf = folder / 'arm6_continuous.urdf'
    text = ARM_URDF.read_text().replace('<joint name="wrist_3_joint" type="revolute">',
                                        '<joint name="wrist_3_joint" type="continuous">')
    urdf.write_text(text)
    robot, arm = truth_arm(urdf)
    wraps = robot.continuous_joints()
    assert wraps.tolist() == [False] * 5 + [True]
    # The wrist sways about pi, so that it crosses the wrap several times.
    stream = smooth_run(arm, SECONDS, 500.0, np.random.default_rng(22), 1.0,
                        centre=[np.nan] * 5 + [np.pi])
    calibration = folder / 'oracle.yaml'
    write_calibration(calibration, arm.oracle_calibration())
    reported = wrapped(stream.positions, wraps)
    assert np.sum(np.abs(np.diff(reported[:, 5])) > np.pi) >= 2
    return robot, arm, stream, urdf, calibration, wraps, folder


def test_a_continuous_joint_wrapping_is_no_motion_on_the_nodes_path(continuous):
    robot, arm, stream, _, _, wraps, _ = continuous
    cal = arm.oracle_calibration()
    results = {}
    for with_velocities in (True, False):
        for wrap in (None, wraps):
            published, pipeline = node_pipeline(robot, cal, driver_messages(
                stream, robot.joint_names, wraps=wrap, with_velocities=with_velocities))
            assert pipeline.stream.segments.jumps == 0
            assert np.abs(pipeline.stream.motion.velocities).max() < 2.0
            results[with_velocities, wrap is None] = error_of(published, stream)
    for with_velocities in (True, False):
        (wrapped_rms, share), (plain_rms, _) = (results[with_velocities, w]
                                                for w in (False, True))
        assert share > 0.99
        assert wrapped_rms <= WORSE * plain_rms, (with_velocities, wrapped_rms, plain_rms)
        assert plain_rms < 0.5


def estimate_file(urdf, calibration, csv, out, *extra):
    text = io.StringIO()
    assert main(['estimate', '--urdf', str(urdf), '--calibration', str(calibration),
                 '--samples', str(csv), '--out', str(out), *extra], out=text) == 0
    w = np.genfromtxt(out, delimiter=',', names=True)
    return text.getvalue(), np.column_stack([w[c] for c in ('fx', 'fy', 'fz', 'tx', 'ty',
                                                            'tz')])


@pytest.mark.parametrize('extra', [(), ('--causal',), ('--dynamics', 'static')])
def test_a_continuous_joint_wrapping_in_a_positions_only_file(continuous, extra):
    """`estimate` (zero-phase, --causal, static) gives the unwrapped file's wrench."""
    robot, arm, stream, urdf, calibration, wraps, folder = continuous
    layout = load_layout(SENSORS)
    outputs = []
    for name, positions in (('plain', stream.positions),
                            ('wrapped', wrapped(stream.positions, wraps))):
        stream_copy = type(stream)(stream.stamps, positions, None, stream.readings,
                                   stream.wrenches)
        csv = stream_copy.write(folder / f'{name}.csv', robot, layout.names,
                                with_velocities=False)
        text, w = estimate_file(urdf, calibration, csv, folder / f'{name}{len(extra)}.out.csv',
                                *extra)
        assert 'jump' not in text
        outputs.append(w)
    plain, wrapped_w = outputs
    if extra == ('--dynamics', 'static'):
        np.testing.assert_allclose(wrapped_w, plain, rtol=0, atol=1e-9)
        return
    ok = np.isfinite(plain[:, 0]) & np.isfinite(wrapped_w[:, 0])
    assert ok.mean() > 0.99
    plain_rms = force_rms(plain[ok], stream.wrenches[ok])
    assert force_rms(wrapped_w[ok], stream.wrenches[ok]) <= WORSE * plain_rms
    assert plain_rms < 1.0


def test_the_unwrapped_batch_and_stream_motions_agree(continuous):
    """joint_motion over a wrapped recording gives the stream's (JointMotion's) numbers."""
    robot, _, stream, _, _, wraps, _ = continuous
    from torque_calib_ros.core.model.joint_motion import joint_motion_rows
    q = wrapped(stream.positions, wraps)
    rule = SegmentRule.of(robot)
    for zero_phase in (False, True):
        fast = joint_motion(stream.stamps, q, None, 20.0, zero_phase, rule)
        rows = joint_motion_rows(stream.stamps, q, None, 20.0, zero_phase, rule)
        for x, y in zip(fast, rows):
            np.testing.assert_array_equal(x, y)
        v_true = joint_motion(stream.stamps, stream.positions, None, 20.0, zero_phase, rule)[0]
        assert np.abs(fast[0] - v_true).max() < 1e-6


def test_identify_takes_the_same_motion_from_a_wrapped_run(continuous):
    """The run identify takes (core/identification/recorded_run.py): wrapped, the same."""
    from torque_calib_ros.core.identification.recorded_run import run_of
    robot, _, stream, _, _, wraps, _ = continuous
    runs = []
    for positions in (stream.positions, wrapped(stream.positions, wraps)):
        copy = type(stream)(stream.stamps, positions, None, stream.readings, stream.wrenches)
        runs.append(run_of(copy.samples(with_velocities=False), robot, 20.0, 'run.csv')[0])
    plain, wrapped_run = runs
    np.testing.assert_allclose(wrapped_run.velocities, plain.velocities, rtol=0, atol=1e-9)
    np.testing.assert_allclose(wrapped_run.accelerations, plain.accelerations, rtol=0,
                               atol=1e-6)
    assert np.abs(plain.velocities[:, 5]).max() < 1.5
