"""The fault monitor's parts alone, against known truth: synthetic noise and residuals."""
from types import SimpleNamespace

import numpy as np
import pytest

from torque_calib_ros.core.monitoring.exclusion import Exclusion
from torque_calib_ros.core.monitoring.fault_monitor import MonitorSettings
from torque_calib_ros.core.monitoring.isolation import explain
from torque_calib_ros.core.monitoring.live_noise import LiveNoise, NOISE_SAMPLES
from torque_calib_ros.core.monitoring.monitor_result import monitor_result
from torque_calib_ros.core.monitoring.residual_test import chi2_threshold, ResidualWindow
from torque_calib_ros.core.monitoring.sensor_checks import OverflowGuard, SensorChecks

NOISE = np.array([0.01, 0.02, 0.05])   # the calibration's gauge noise


def run_noise(readings, held, jumps=()):
    """Feed rows of readings to a LiveNoise; -> it, and the changed flags of each sample."""
    guard = OverflowGuard()
    live = LiveNoise(NOISE, guard)
    changed = []
    for k, z in enumerate(readings):
        guard.samples += 1
        changed.append(live.track(z, k in jumps, held))
    return live, changed


def test_live_noise_from_first_differences_while_held():
    rng = np.random.default_rng(3)
    truth = 2.0 * NOISE
    live, changed = run_noise(rng.normal(5.0, truth, (20 * NOISE_SAMPLES, 3)), held=True)
    # A change below STUCK_FRACTION of the noise is rare in white noise.
    assert changed[0] is None and np.mean(changed[1:]) > 0.999
    np.testing.assert_allclose(np.sqrt(live.var), truth, rtol=0.1)
    np.testing.assert_allclose(live.ratio(), 2.0, rtol=0.1)


def test_live_noise_from_second_differences_while_moving():
    rng = np.random.default_rng(4)
    n = 20 * NOISE_SAMPLES
    k = np.arange(n)[:, None]
    # A ramp of 100 sigmas per sample with a slow bend: first differences see the motion.
    motion = NOISE * (100.0 * k + 1e-3 * k**2)
    z = motion + rng.normal(0.0, NOISE, (n, 3))
    live, _ = run_noise(z, held=False)
    np.testing.assert_allclose(np.sqrt(live.var), NOISE, rtol=0.1)
    # The same stream taken as held (first differences) would read the motion as noise.
    wrong, _ = run_noise(z, held=True)
    assert (np.sqrt(wrong.var) > 10.0 * NOISE).all()


def test_live_noise_is_not_carried_across_a_segment_change():
    rng = np.random.default_rng(5)
    quiet = rng.normal(0.0, NOISE, (2 * NOISE_SAMPLES, 3))
    step = quiet.copy()
    step[NOISE_SAMPLES:] += 1000.0 * NOISE   # the gauges step with the pose
    for held in (True, False):
        before, _ = run_noise(step[:NOISE_SAMPLES], held)
        # Across the jump (and, moving, at the sample after it: one difference only) no
        # difference is taken: the variance stays the quiet one.
        over, _ = run_noise(step[:NOISE_SAMPLES + 1 + (not held)], held, jumps={NOISE_SAMPLES})
        assert over.count == before.count
        np.testing.assert_array_equal(over.var, before.var)
        # Taken as one segment, the step inflates it (clipped, by about 24 / NOISE_SAMPLES).
        joined, _ = run_noise(step[:NOISE_SAMPLES + 2], held)
        assert (joined.var > 1.03 * before.var).all()
        # And after the jump the estimate goes on from the new segment's noise.
        after, _ = run_noise(step, held, jumps={NOISE_SAMPLES})
        np.testing.assert_allclose(np.sqrt(after.var), NOISE, rtol=0.15)


def test_a_gauge_that_does_not_change_is_not_changed():
    z = np.random.default_rng(6).normal(0.0, NOISE, (10, 3))
    z[:, 1] = 1.0
    _, changed = run_noise(z, held=True)
    assert [c.tolist() for c in changed[1:]] == [[True, False, True]] * 9


def weighted_solve(a, y, sigma, active):
    """Weighted least squares on the active rows: -> (x, covariance)."""
    aw = a[active] / sigma[active, None]
    cov = np.linalg.inv(aw.T.dot(aw))
    return cov.dot(aw.T.dot(y[active] / sigma[active])), cov


def synthetic(rng, m=8, fault=None, size=20.0, active=None):
    """One sample's estimate of a random system of m rows, 3 unknowns; row `fault` offset."""
    active = np.ones(m, dtype=bool) if active is None else active
    a = rng.normal(0.0, 1.0, (m, 3))
    sigma = rng.uniform(0.5, 2.0, m)
    y = a.dot(rng.normal(0.0, 1.0, 3)) + rng.normal(0.0, sigma)
    if fault is not None:
        y[fault] += size * sigma[fault]
    system = SimpleNamespace(a=a, y=y, sigma=sigma)
    return synthetic_solve(SimpleNamespace(system=system, active=active))


def synthetic_solve(est):
    """Solve a synthetic estimate's system again on its active rows (after a change)."""
    s = est.system
    est.solution, est.solution_covariance = weighted_solve(s.a, s.y, s.sigma, est.active)
    return est


def chi2(est, active):
    """Return the weighted residual sum of the rows `active`, solved on them alone."""
    s = est.system
    x, _ = weighted_solve(s.a, s.y, s.sigma, active)
    return float(np.sum(((s.y - s.a.dot(x)) / s.sigma)[active]**2))


def test_residual_stats_are_the_chi_square_of_each_hypothesis_solve():
    rng = np.random.default_rng(7)
    window = ResidualWindow(8, 10, 3)   # 5 redundant rows: pairs are tested too
    est = synthetic(rng, fault=2)
    all_rows = np.ones(8, dtype=bool)
    total, single, double, drop = window.stats(est)
    assert total == pytest.approx(chi2(est, all_rows), rel=1e-9)
    for k in range(8):
        without = all_rows.copy()
        without[k] = False
        assert single[k] == pytest.approx(chi2(est, without), rel=1e-9)
        for j in range(k + 1, 8):
            pair = without.copy()
            pair[j] = False
            assert double[k, j] == pytest.approx(chi2(est, pair), rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(drop, total - single, rtol=1e-9)
    # The faulty row's removal leaves the least.
    assert int(np.argmin(single)) == 2


def test_hypotheses_keeping_a_row_out_of_the_solve_are_inconsistent():
    # Row 5 is out of range (absurd): the tests' solve is of the others.
    rng = np.random.default_rng(8)
    trusted = np.ones(8, dtype=bool)
    trusted[5] = False
    est = synthetic(rng, fault=5, active=trusted)
    total, single, double, drop = ResidualWindow(8, 10, 3).stats(est)
    assert total == np.inf
    assert single[5] == pytest.approx(chi2(est, trusted), rel=1e-9)
    assert np.isinf(np.delete(single, 5)).all()
    for k in range(8):
        if k != 5:
            both = trusted.copy()
            both[k] = False
            assert double[min(k, 5), max(k, 5)] == pytest.approx(chi2(est, both), rel=1e-9)
    assert double[0, 1] == np.inf and drop[5] == np.inf


def run_window(fault, samples=50, m=8, window=50, seed=9):
    """Capped statistics of a moving arm's samples in a window; -> it and the last count."""
    rng = np.random.default_rng(seed)
    rows = ResidualWindow(m, window, 3)
    count = 0
    for _ in range(samples):
        count = rows.add(*rows.capped(*rows.stats(synthetic(rng, m, fault))))
    return rows, count


def test_one_unexplained_sample_cannot_trip_the_window_alone():
    rows, count = run_window(fault=4, samples=1)
    assert count == 1
    # A 20-sigma row is far beyond the single-sample threshold: capped at it, and passes.
    assert rows.total(1) == pytest.approx(chi2_threshold(rows.dof))
    assert rows.consistent(count)


def test_a_persistent_fault_fails_the_window_and_names_its_sensor():
    rows, count = run_window(fault=4)
    assert count == 50 and not rows.consistent(count)
    assert rows.passing(1, count) == [(4,)]
    found = explain(rows, count, np.zeros(8, dtype=bool), 'abcdefgh')
    assert found.left_out == found.named == (4,)


def test_a_second_fault_is_named_as_a_pair_with_three_redundant_rows():
    rng = np.random.default_rng(10)
    rows = ResidualWindow(8, 50, 3)
    for _ in range(50):
        est = synthetic(rng, fault=4)
        est.system.y[1] += 20.0 * est.system.sigma[1]
        est = synthetic_solve(est)
        count = rows.add(*rows.capped(*rows.stats(est)))
    assert rows.passing(1, count) == [] and rows.passing(2, count)[0] == (1, 4)
    found = explain(rows, count, np.zeros(8, dtype=bool), 'abcdefgh')
    assert found.named == (1, 4) and 'two sensors' in found.message


def test_healthy_noise_passes_the_window():
    rows, count = run_window(fault=None)
    assert rows.consistent(count)
    assert rows.total(count) == pytest.approx(rows.dof * count, rel=0.2)   # chi-square's mean


def test_a_reset_empties_the_window():
    rows, count = run_window(fault=4)
    rows.reset()
    assert rows.count == 0


class FakeEstimator:
    """The estimator's part Exclusion uses: usable sensors and a solve of given rows."""

    def __init__(self, m):
        self.usable = list(range(m))
        self.solved = []

    def solve(self, system, active):
        self.solved.append(active)
        return SimpleNamespace(condition=1.0, active=active)


def exclusion(m=6, exclude_faulty=True):
    settings = MonitorSettings(hold_time=1.0, exclude_faulty=exclude_faulty)
    return Exclusion(FakeEstimator(m), 3, settings)


def test_an_excluded_sensor_is_readmitted_after_hold_time_of_agreement():
    rows = exclusion()
    rows.last_bad[2] = 10.0
    rows.exclude(2)
    assert rows.active.tolist() == [True, True, False, True, True, True]
    assert rows.used == 5 and rows.excluded('abcdef') == ('c',) and rows.version == 1
    agree = np.ones(6, dtype=bool)
    reasons = {2: 'jumped'}
    rows.readmit(10.999, {}, reasons, agree)
    assert not rows.active[2] and reasons == {2: 'jumped'} and rows.clear_samples[2] == 1
    rows.readmit(11.0, {}, reasons, agree)
    assert rows.active[2] and rows.all_in() and reasons == {}
    assert rows.version == 2 and rows.excluded('abcdef') == ()


def test_a_restart_readmits_every_sensor_and_forgets_the_holds():
    rows = exclusion()
    rows.last_bad[[1, 4]] = 5.0
    rows.exclude(1)
    rows.exclude(4)
    rows.restart()
    assert rows.all_in() and rows.version == 3 and np.isinf(rows.last_bad).all()


def test_disagreement_or_a_fault_restarts_the_hold():
    rows = exclusion()
    rows.last_bad[4] = 0.0
    rows.exclude(4)
    disagree = np.ones(6, dtype=bool)
    disagree[4] = False
    rows.readmit(0.5, {}, {}, disagree)        # disagrees: the hold starts again at 0.5
    rows.readmit(1.25, {}, {}, np.ones(6, dtype=bool))
    assert not rows.active[4] and rows.last_bad[4] == 0.5
    rows.readmit(1.5, {4: 'stuck'}, {}, None)  # faulty per-sensor: again, at 1.5
    rows.readmit(2.25, {}, {}, None)
    assert not rows.active[4]
    rows.readmit(2.5, {}, {}, None)            # without the residual test: faults only
    assert rows.active[4]


def test_exclusion_only_when_allowed_and_no_solve_below_the_unknowns():
    rows = exclusion(exclude_faulty=False)
    rows.exclude(1)
    assert rows.all_in() and rows.version == 0
    rows = exclusion(m=4)
    system = object()
    assert rows.solve(system).active is None          # all rows: the estimator's own mask
    rows.exclude(0)
    est = rows.solve(system)
    assert est.active.tolist() == [False, True, True, True]
    assert est.active is not rows.active              # a copy: the estimate keeps it
    rows.exclude(1)
    assert rows.solve(system) is None


def sensor_checks(m=4, stuck_time=0.05, jump_sigma=30.0):
    estimator = SimpleNamespace(usable=list(range(m)), bias=np.zeros(m))
    calibration = SimpleNamespace(sensors=[SimpleNamespace(reading_range=(-1.0, 1.0))] * m)
    settings = MonitorSettings(stuck_time=stuck_time, jump_sigma=jump_sigma)
    guard = OverflowGuard()
    return SensorChecks(estimator, calibration, np.full(m, 0.01), settings, guard), guard


def test_range_is_the_calibrations_with_its_margin():
    checks, guard = sensor_checks()
    # Range [-1, 1], span 2, margin 3 spans: [-7, 7].
    assert checks.out_of_range(np.array([6.9, -6.9, 0.0, 0.0])) is None
    out = checks.out_of_range(np.array([7.1, 0.0, -1e300, 0.0]))
    assert out.tolist() == [True, False, True, False] and guard.absurd_until >= guard.samples
    bad = checks.check(0.0, np.zeros(4), out, None, None, None, np.ones(4, dtype=bool))
    assert sorted(bad) == [0, 2] and 'outside the range' in bad[0]


def test_a_quiet_gauge_is_stuck_while_its_witnesses_change():
    checks, _ = sensor_checks()
    active = np.ones(4, dtype=bool)
    z = np.zeros(4)
    checks.check(0.0, z, None, None, None, None, active)
    quiet = np.array([True, True, False, True])
    found = [checks.check(t, z, None, quiet, None, None, active)
             for t in np.arange(1, 8) * 0.01]
    assert found[:4] == [{}] * 4 and list(found[4]) == [2] and 'stuck' in found[4][2]
    # Not when fewer than two trusted gauges witness the change.
    checks, _ = sensor_checks()
    checks.check(0.0, z, None, None, None, None, active)
    few = np.array([True, False, False, True])
    found = [checks.check(t, z, None, np.array([True, False, False, False]), None, None, few)
             for t in np.arange(1, 8) * 0.01]
    assert found == [{}] * 7


def test_a_lone_jump_is_named_a_shared_one_is_a_contact():
    checks, _ = sensor_checks()
    active, changed = np.ones(4, dtype=bool), np.ones(4, dtype=bool)
    a, last = np.eye(4)[:, :3], np.zeros(3)
    checks.check(0.0, np.zeros(4), None, None, None, None, active)
    lone = SimpleNamespace(a=a, y=np.array([0.0, 0.0, 0.0, 0.5]), sigma=np.full(4, 0.01))
    bad = checks.check(0.01, np.zeros(4), None, changed, lone, last, active)
    assert list(bad) == [3] and 'jumped by 50 sigma' in bad[3]
    shared = SimpleNamespace(a=a, y=np.array([0.0, 0.07, 0.0, 0.5]), sigma=np.full(4, 0.01))
    assert checks.check(0.02, np.zeros(4), None, changed, shared, last, active) == {}
    # A row out of the solve (faulty, or recovering from stuck) neither hides it nor jumps.
    without = np.array([True, False, True, True])
    assert list(checks.check(0.03, np.zeros(4), None, changed, shared, last, without)) == [3]
    alone = SimpleNamespace(a=a, y=np.array([0.0, 0.5, 0.0, 0.0]), sigma=np.full(4, 0.01))
    assert checks.check(0.04, np.zeros(4), None, changed, alone, last, without) == {}


def test_the_result_names_the_suspects_and_says_what_was_done():
    est = SimpleNamespace()
    names = ['a', 'b', 'c']
    result = monitor_result(est, names, {2: 'stuck', 0: 'jumped'}, (), True, 'all agree')
    assert result.publish and list(result.suspects) == ['a', 'c']
    assert result.message == 'suspect sensors still used (exclude_faulty is false)'
    result = monitor_result(est, names, {2: 'stuck'}, ('c',), False, 'all agree')
    assert result.message == 'excluded: c; the others determine the wrench'
    assert result.used == ('a', 'b')
    result = monitor_result(None, names, {2: 'stuck'}, ('c',), True, 'too few')
    assert not result.publish and result.message == 'too few' and result.changed
