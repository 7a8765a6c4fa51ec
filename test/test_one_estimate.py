"""
One estimate, right on any input: the inputs users have, through every offline path.

Independent static poses in one file, a stream that jumps between held poses, two
recordings joined: the segmentation (core/model/segments.py) says what each is, the default
`estimate` is right on it and says what it assumed, the node's pipeline (`--causal`, the
stream core) gives the batch path's numbers, and gauge faults on a jumping stream are
named within a second while the wrench stays that of the solve without the faulty sensor.
"""
import io
import re

from conftest import ARM_URDF, MIXED_AXES_URDF, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest
from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.contact.payload import identify_payload, static_wrenches
from torque_calib_ros.core.contact.still_periods import StillPeriods
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.model.joint_motion import joint_motion, joint_motion_rows
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.model.segments import (IGNORED, MAX_GAP, pair_kind, RESET_JUMP,
                                                  segment_rows, Segmenter, SegmentRule,
                                                  SPEED_MARGIN, stale, STEP_TOLERANCE)
from torque_calib_ros.sim.faults import GaugeFault
from torque_calib_ros.sim.truth import (calibration_samples, random_positions, table1_sensors,
                                        TruthArm)
from torque_calib_ros.tools.arguments import terminal_stages
from torque_calib_ros.tools.cli import main
from torque_calib_ros.tools.replay import pipeline_of, replay_samples
from user_inputs import force_rms, held_poses, independent_poses, joined_runs

RATE = 500.0    # Hz of the streams
HOLD = 5        # samples a pose is held: a jump every 10 ms, as the rig
FAULT_START = 1.503   # s, inside a held pose


def truth_arm(urdf, seed=3):
    robot = Robot.from_file(urdf, gravity=TILTED_GRAVITY)
    layout = load_layout(SENSORS)
    sensors = table1_sensors(0.01, np.random.default_rng(seed))
    return robot, layout, TruthArm(robot, layout, sensors)


@pytest.fixture(scope='module')
def arm6(tmp_path_factory):
    robot, layout, arm = truth_arm(ARM_URDF)
    path = tmp_path_factory.mktemp('one') / 'oracle.yaml'
    write_calibration(path, arm.oracle_calibration())
    return robot, layout, arm, path


def estimate(urdf, cal, csv, out, *extra):
    text = io.StringIO()
    code = main(['estimate', '--urdf', str(urdf), '--calibration', str(cal), '--samples',
                 str(csv), '--out', str(out), *extra], out=text)
    assert code == 0
    w = np.genfromtxt(out, delimiter=',', names=True)
    columns = ('fx', 'fy', 'fz', 'tx', 'ty', 'tz')
    return text.getvalue(), np.column_stack([w[c] for c in columns])


def test_the_stream_and_the_batch_segmentation_agree():
    """Segmenter (the nodes') and segment_rows (the files') on gaps, jumps, reorders."""
    rng = np.random.default_rng(2)
    rule = SegmentRule(np.array([1.0, 2.0, 3.0]), np.array([False, False, True]))
    t = np.arange(3000) * 0.002 + rng.uniform(-4e-4, 4e-4, 3000)
    t[101:104] = t[100]                  # repeated stamps
    t[700] = t[699] - 0.01               # one going back
    t[2000:] += 0.8                      # a gap
    t[2500:] -= 100.0                    # a new time base (a simulation restarted): a gap
    q = np.cumsum(rng.normal(0.0, 3e-4, (3000, 3)), axis=0)
    q[[300, 301, 1500], :] += [0.5, 0.0, 0.0]        # jumps there and back: 4
    q[102, 1] += 0.3                     # a step at a repeated stamp: dropped, no jump
    q[900:, 2] += 2.0 * np.pi            # a continuous joint wraps: no jump
    segments = Segmenter(rule)
    stream = [segments.update(a, b) for a, b in zip(t, q)]
    batch = segment_rows(rule, t, q)
    np.testing.assert_array_equal(batch.role, stream)
    assert (batch.jumps, batch.gaps) == (segments.jumps, segments.gaps) == (4, 2)
    assert batch.count == segments.segment + 1 == 7
    # The continuous joint unwrapped: no 2 pi step, the stream's positions to the bit.
    segments = Segmenter(rule)
    unwrapped = []
    for a, b in zip(t, q):
        if segments.update(a, b) != IGNORED:
            unwrapped.append(segments.unwrapped)
    np.testing.assert_array_equal(batch.unwrapped[batch.role != IGNORED], unwrapped)
    kept = batch.unwrapped[batch.role != IGNORED]
    assert np.abs(np.diff(kept[:, 2])).max() < 0.01
    np.testing.assert_allclose(np.mod(kept[:, 2] - q[batch.role != IGNORED, 2] + np.pi,
                                      2 * np.pi), np.pi, atol=1e-9)
    # Ignored: the repeated stamps at 101-103 (whatever their pose), and 700 going back.
    assert np.flatnonzero(batch.role == IGNORED).tolist() == [101, 102, 103, 700]
    assert segments.repeated == 4


def test_the_compiled_pair_rule_is_the_rule_in_array_code():
    """pair_kind and stale, pair by pair, against the module's rule written in numpy."""
    rng = np.random.default_rng(4)
    rule = SegmentRule(np.array([1.0, 2.0, 3.0, 0.5]), np.array([False, True, False, True]))
    t = np.concatenate([[0.0], np.cumsum(rng.choice([0.0, 1e-3, 0.01, 0.6, -0.1, -2.0], 4000,
                                                    p=[0.2, 0.3, 0.3, 0.1, 0.05, 0.05]))])
    dt = np.diff(t)
    # Steps about the allowance, so that both sides of every joint's line are hit.
    allowed = SPEED_MARGIN * np.outer(np.abs(dt), rule.speed_limits) + STEP_TOLERANCE
    steps = allowed * rng.uniform(0.5, 1.5, allowed.shape) * rng.choice([-1, 1], allowed.shape)
    steps[:, rule.wraps] += 2.0 * np.pi * rng.integers(-2, 3, (len(dt), 2))
    q = np.concatenate([np.zeros((1, 4)), np.cumsum(steps, axis=0)])
    v = rng.choice([0.0, 0.5], (len(t), 4))
    repeat = rng.uniform(size=len(t)) < 0.1
    for k in np.flatnonzero(repeat)[1:]:
        q[k], v[k] = q[k - 1], v[k - 1]
    kinds = [pair_kind(d, q[k + 1], q[k], rule.speed_limits, rule.wraps)
             for k, d in enumerate(dt)]
    size = np.abs(np.diff(q, axis=0))
    wrapped = np.mod(size[:, rule.wraps], 2.0 * np.pi)
    size[:, rule.wraps] = np.minimum(wrapped, 2.0 * np.pi - wrapped)
    duplicate = (dt >= -RESET_JUMP) & (dt <= 0.0)
    gap = ~duplicate & ((dt > MAX_GAP) | (dt < -RESET_JUMP))
    jump = ~duplicate & ~gap & (size > allowed).any(axis=1)
    want = np.where(duplicate, 3, np.where(gap, 1, np.where(jump, 2, 0)))
    np.testing.assert_array_equal(kinds, want)
    assert {0, 1, 2, 3} <= set(kinds)
    assert (gap & (dt < 0)).any() and (duplicate & (dt < 0)).any()
    repeats = [stale(d, q[k + 1], q[k], v[k + 1], v[k]) for k, d in enumerate(dt)]
    same = (q[1:] == q[:-1]).all(axis=1) & (v[1:] == v[:-1]).all(axis=1)
    np.testing.assert_array_equal(repeats, (dt > 0) & same & (v[1:] != 0).any(axis=1))
    assert any(repeats)


def test_the_filters_restart_at_jumps_row_by_row_as_in_the_node():
    """joint_motion's array code gives JointMotion's numbers across jumps, both phases."""
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 2.0, 0.002)
    q = np.sin(t[:, None] * [1.0, 2.0]) + np.where(t[:, None] > 1.0, 0.7, 0.0)
    q[400:405] = q[400]                  # a held pose jumped to and from
    v = np.cos(t[:, None] * [1.0, 2.0]) + rng.normal(0.0, 1e-3, q.shape)
    for velocities in (None, v):
        for zero_phase in (False, True):
            fast = joint_motion(t, q, velocities, 20.0, zero_phase)
            rows = joint_motion_rows(t, q, velocities, 20.0, zero_phase)
            for x, y in zip(fast, rows):
                assert np.abs(x - y).max() < 1e-9 * np.abs(y).max()
            # Nothing differentiated across the jump at 1 s: no spike.
            assert np.abs(fast[1]).max() < 10.0


@pytest.mark.parametrize('urdf', [ARM_URDF, MIXED_AXES_URDF])
def test_a_file_of_independent_poses_is_read_as_static_poses(urdf, tmp_path):
    robot, layout, arm = truth_arm(urdf)
    write_calibration(tmp_path / 'cal.yaml', arm.oracle_calibration())
    stream = independent_poses(arm, 200, np.random.default_rng(5), dt=0.01)
    csv = stream.write(tmp_path / 'poses.csv', robot, layout.names)
    text, default = estimate(urdf, tmp_path / 'cal.yaml', csv, tmp_path / 'w.csv')
    _, static = estimate(urdf, tmp_path / 'cal.yaml', csv, tmp_path / 's.csv', '--dynamics',
                         'static')
    assert 'read as 200 independent static poses' in text
    assert '200 segments, 199 position jumps' in text
    assert force_rms(default, stream.wrenches) <= 1.05 * force_rms(static, stream.wrenches)
    assert force_rms(static, stream.wrenches) < 0.1


def test_two_recordings_joined_are_two_segments(arm6, tmp_path):
    """Positions and stamps only: the jump restarts the filters instead of a 10^3 N spike."""
    robot, layout, arm, cal = arm6
    stream = joined_runs(arm, 4.0, RATE, np.random.default_rng(6))
    positions_only = stream.write(tmp_path / 'joined.csv', robot, layout.names,
                                  with_velocities=False)
    text, w = estimate(ARM_URDF, cal, positions_only, tmp_path / 'w.csv')
    assert '2 segments, 1 position jump' in text
    # The oracle: the true model with the true joint motion, on the same gauges.
    truth = WrenchEstimator(robot, arm.oracle_calibration())
    exact = truth.estimate_many(stream.positions, stream.readings, velocities=stream.velocities,
                                accelerations=joint_motion(stream.stamps, stream.positions,
                                                           stream.velocities, 100.0, True)[1])
    oracle = force_rms(exact.wrench, stream.wrenches)
    assert oracle < 0.1
    assert force_rms(w, stream.wrenches) < 3.0 * oracle
    jump = int(4.0 * RATE)
    assert force_rms(w, stream.wrenches, slice(jump - 50, jump + 50)) < 1.0


def test_the_causal_replay_of_a_held_pose_stream_is_the_static_estimate(arm6, tmp_path):
    robot, layout, arm, cal = arm6
    stream = held_poses(arm, 100, HOLD, RATE, np.random.default_rng(7))
    csv = stream.write(tmp_path / 'held.csv', robot, layout.names, with_velocities=False)
    text, causal = estimate(ARM_URDF, cal, csv, tmp_path / 'c.csv', '--causal')
    _, static = estimate(ARM_URDF, cal, csv, tmp_path / 's.csv', '--dynamics', 'static')
    _, default = estimate(ARM_URDF, cal, csv, tmp_path / 'd.csv')
    assert '100 segments, 99 position jumps' in text
    assert f'published {len(stream.stamps)}' not in text   # said as "N of N"
    assert f'{len(stream.stamps)} of {len(stream.stamps)} gauge samples published' in text
    # Each held pose is still: every path gives the static solve to rounding.
    np.testing.assert_allclose(causal, static, rtol=0, atol=1e-9)
    np.testing.assert_allclose(default, static, rtol=0, atol=1e-9)
    assert force_rms(static, stream.wrenches) < 0.1


def fault_replay(arm, robot, cal, fault, seconds, seed):
    stream = held_poses(arm, int(seconds * RATE / HOLD), HOLD, RATE,
                        np.random.default_rng(seed), fault=fault)
    estimator = WrenchEstimator(robot, cal)
    replay = replay_samples(pipeline_of(estimator, cal, robot, 40.0), stream.samples())
    return stream, replay


@pytest.mark.fault_monitor
def test_a_clean_minute_of_jumping_poses_raises_no_alarm(arm6):
    robot, layout, arm, _ = arm6
    stream, replay = fault_replay(arm, robot, arm.oracle_calibration(), None, 60.0, 8)
    assert replay.changes == 0 and replay.counts == {'published': len(stream.stamps)}


@pytest.mark.fault_monitor
@pytest.mark.parametrize('kind', ['bias', 'stuck'])
@pytest.mark.parametrize('sensor', range(8))
def test_faults_on_a_jumping_stream_are_named_and_the_rest_solve(arm6, kind, sensor):
    """60-sigma bias or stuck, any sensor: named within 1 s, the wrench then the reduced one."""
    robot, layout, arm, _ = arm6
    cal = arm.oracle_calibration()
    size = 60.0 * arm.noise[sensor] if kind == 'bias' else 0.0
    stream, replay = fault_replay(arm, robot, cal, GaugeFault(kind, sensor, FAULT_START, size),
                                  3.0, 20 + sensor)
    name = layout.names[sensor]
    named = [line for line in replay.findings if name in line]
    assert named, replay.findings
    assert float(named[0].split(' at ')[1].split(' s')[0]) - FAULT_START < 1.0
    wrench = np.array(replay.wrenches)
    after = (stream.stamps > FAULT_START + 1.0) & np.isfinite(wrench[:, 0])
    assert after.sum() > 0.9 * np.sum(stream.stamps > FAULT_START + 1.0)
    # The solve without that sensor on the same samples, and what its covariance expects.
    reduced = WrenchEstimator(robot, cal)
    active = np.arange(8) != sensor
    solves = [reduced.estimate(q, z, active=active)
              for q, z in zip(stream.positions[after], stream.readings[after])]
    expected = np.sqrt(np.mean([np.trace(e.covariance[:3, :3]) / 3.0 for e in solves]))
    error = force_rms(wrench[after], stream.wrenches[after])
    assert error <= 1.25 * force_rms([e.wrench for e in solves], stream.wrenches[after])
    assert error <= 1.25 * expected


def test_identify_payload_after_held_poses_reached_by_jumps(arm6):
    """Zero velocities all along: each held pose is still period of its own."""
    robot, layout, arm, _ = arm6
    estimator = WrenchEstimator(robot, arm.oracle_calibration())
    rng = np.random.default_rng(9)
    poses = held_poses(arm, 8, 300, RATE, rng, max_force=0.0)
    mass, com = 0.4, (0.01, -0.02, 0.05)
    periods = StillPeriods(0.01, 0.5, 8)
    segments = Segmenter(SegmentRule.of(robot))
    for t, q, v in zip(poses.stamps, poses.positions, poses.velocities):
        periods.joint_state(t, q, v, segments.update(t, q))
        periods.add(t, q, arm.readings(q, load_kg=mass, load_com=com, rng=rng))
    found = periods.recent_periods()
    assert len(found) == 8
    fit = identify_payload(*static_wrenches(estimator, found))
    assert fit.mass == pytest.approx(mass, abs=0.01)
    np.testing.assert_allclose(fit.com, com, atol=0.01)


def test_stale_driver_rows_are_dropped_before_differentiation(arm6, tmp_path):
    """Repeated states (same positions and velocities, a later stamp) as a driver's stale read."""
    robot, layout, arm, cal = arm6
    stream = joined_runs(arm, 2.0, RATE, np.random.default_rng(12))
    rng = np.random.default_rng(13)
    stale = np.sort(rng.choice(np.arange(10, len(stream.stamps)), 60, replace=False))
    stale = stale[np.diff(stale, prepend=-2) > 1]        # no two in a row
    rows = np.arange(len(stream.stamps))
    source = rows.copy()
    source[stale] = stale - 1                            # the state of the row before
    stale_q, stale_v = stream.positions[source], stream.velocities[source]
    rule = SegmentRule.of(robot)
    segments = Segmenter(rule)
    roles = [segments.update(t, q, v) for t, q, v in zip(stream.stamps, stale_q, stale_v)]
    batch = segment_rows(rule, stream.stamps, stale_q, stale_v)
    np.testing.assert_array_equal(batch.role, roles)
    assert batch.stale == segments.stale == len(stale)
    assert np.all(batch.role[stale] == IGNORED)
    # Differentiated without them: the other rows' motion is that of the clean file's rows.
    kept = np.setdiff1d(rows, stale)
    v, a = joint_motion(stream.stamps, stale_q, stale_v, 40.0, False, rule)
    v0, a0 = joint_motion(stream.stamps[kept], stream.positions[kept],
                          stream.velocities[kept], 40.0, False, rule)
    np.testing.assert_allclose(a[kept], a0, rtol=0, atol=1e-12)
    stream.positions, stream.velocities = stale_q, stale_v
    csv = stream.write(tmp_path / 'stale.csv', robot, layout.names)
    text, _ = estimate(ARM_URDF, cal, csv, tmp_path / 'w.csv', '--causal')
    assert f'{len(stale)} stale rows (the driver repeated its last state' in text


def test_damped_rows_are_counted_and_most_damped_said_loudly(arm6, tmp_path, capsys):
    robot, layout, arm, cal = arm6
    stream = independent_poses(arm, 30, np.random.default_rng(14))
    csv = stream.write(tmp_path / 'poses.csv', robot, layout.names)
    code = main(['estimate', '--urdf', str(ARM_URDF), '--calibration', str(cal), '--samples',
                 str(csv), '--out', str(tmp_path / 'w.csv'), '--max-condition', '1'])
    out, err = capsys.readouterr()
    assert code == 0
    assert '30 of 30 rows near a singularity (condition over 1: damped' in out
    assert err.count('\n') == 1 and 'warning: most rows (30 of 30) were damped' in err
    main(['estimate', '--urdf', str(ARM_URDF), '--calibration', str(cal), '--samples',
          str(csv), '--out', str(tmp_path / 'w.csv')])
    out, err = capsys.readouterr()
    assert 'near a singularity' not in out and err == ''


def test_a_long_fit_says_its_stages_on_a_terminal_only():
    """
    A fit says its stages on stderr, with the time, on a terminal; nothing otherwise.

    The folds are a counted stage: one line redrawn (carriage returns) with a bar from 0/5
    to 5/5, ended by a newline.
    """
    class Terminal(io.StringIO):

        def isatty(self):
            return True
    assert terminal_stages('fit', io.StringIO()) is None
    terminal = Terminal()
    robot, layout, arm = truth_arm(ARM_URDF)
    rng = np.random.default_rng(15)
    samples = calibration_samples(arm, random_positions(robot, 40, rng),
                                  [(0.0, (0, 0, 0)), (0.5, (0.1, 0, 0.03)),
                                   (0.5, (0, 0.1, 0.03))], rng)
    fit_calibration(robot, layout, samples, stage=terminal_stages('fit', terminal))
    text = terminal.getvalue()
    assert text.endswith('\n')
    lines = text[:-1].split('\n')
    shown = [line.split('\r')[-1] for line in lines]   # what the terminal shows at the end
    assert all(re.match(r'fit: +[0-9.]+ s  ', line) for line in shown)
    assert [re.sub(r'^fit: +[0-9.]+ s  ', '', line).split(' (')[0] for line in shown] == [
        "outliers, first search with the URDF's inertials",
        "the links' inertials with the sensors", 'outliers, on the identified model',
        "each sensor's compliance and actual frame, goodness of fit",
        'held-out force error of each model, fold by fold [########################] 5/5']
    draws = lines[-1].split('\r')[1:]
    assert [re.search(r'\] (\d)/5$', d).group(1) for d in draws] == list('012345')
    assert re.search(r'\[#{0}\.{24}\] 0/5$', draws[0]) and '#' * 10 + '.' in draws[2]
