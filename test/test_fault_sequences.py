"""
Faults in sequence (issue 26, items 4 and 5): no fault or drift leaves the monitor stuck.

A stuck gauge recovers as another one jumps: the monitor tests hypotheses over every
sensor, excluded ones included, so the second fault is named while the first sensor is
still out, the first comes back once the consistent set contains it, and the wrench never
stops while a consistent set determines it. Every gauge drifts, then ~/zero at rest: the
monitor re-based on the zeroed model. The simulated arm of test_core_fault_monitor.py
(500 Hz, pushed, fitted calibration).
"""
from fault_inputs import drift_of_every_gauge, RATE, replay, simulated_arm, stuck_then_bias
import numpy as np
import pytest

from torque_calib_ros.core.contact.tare import GaugeZero
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.monitoring.fault_monitor import MonitorSettings
from torque_calib_ros.sim.routine import Hold

pytestmark = pytest.mark.fault_monitor

STUCK_AT, RECOVER, END = 1.5, 3.0, 6.0   # s
WINDOW = 0.1                             # s: the residual test's 50 samples


@pytest.fixture(scope='module')
def setup():
    return simulated_arm()


def published_error(records, ticks):
    return force_rms([records[k][1].estimate.wrench[:3] - records[k][5][:3] for k in ticks])


def solve_error(estimator, records, ticks, active=None):
    """Force RMS (per axis) of `estimator` on the same ticks' healthy readings."""
    return force_rms([estimator.estimate(records[k][2], records[k][4], active=active).wrench[:3]
                      - records[k][5][:3] for k in ticks])


def longest_gap(records):
    """Return the longest run of samples withheld, in seconds."""
    longest = run = 0
    for _, result, *_ in records:
        run = 0 if result.publish else run + 1
        longest = max(longest, run)
    return longest / RATE


# joint -> link, link -> joint, joint -> joint, link -> link. The jump check names a
# 60-sigma bias at its first sample; the cases without it leave the residual test alone.
@pytest.mark.parametrize('stuck,biased,jump_check', [
    (1, 6, True), (7, 0, True), (0, 4, True), (6, 7, True),
    (1, 6, False), (2, 7, False), (4, 1, False)])
def test_a_new_fault_is_named_while_the_first_is_out_and_the_first_comes_back(
        setup, stuck, biased, jump_check):
    robot, arm, cal, _ = setup
    settings = MonitorSettings(jump_sigma=30.0 if jump_check else 1e9)
    records, est = replay(setup, END, stuck_then_bias(arm.noise, stuck, biased, STUCK_AT,
                                                      RECOVER), settings)
    a, b = est.sensor_names[stuck], est.sensor_names[biased]
    assert any(a in r.excluded for t, r, *_ in records if t < RECOVER)
    named = next(t for t, r, *_ in records if t >= RECOVER and b in r.suspects) - RECOVER
    assert named < 1.0
    after = [r for t, r, *_ in records if t >= RECOVER]
    # The first is back: after a clean window when the rest need it, else after its hold
    # (1 s); the second still out; nobody else suspect.
    back = next(t for t, r, *_ in records if t >= RECOVER and a not in r.excluded) - RECOVER
    assert named <= back <= settings.hold_time + WINDOW
    assert after[-1].excluded == (b,)
    assert all(set(r.suspects) <= {a, b} for r in after)
    if jump_check:
        assert all(r.publish for _, r, *_ in records)
    else:
        # Until the stuck samples leave the window no consistent set can be verified.
        assert longest_gap(records) <= WINDOW + 0.02
    without = np.ones(len(cal.sensors), dtype=bool)
    without[biased] = False
    ticks = [k for k, (t, r, *_) in enumerate(records) if t >= RECOVER + back and r.publish]
    assert len(ticks) > 0.9 * RATE * (END - RECOVER - back)
    assert published_error(records, ticks) < 1.25 * solve_error(
        WrenchEstimator(robot, cal), records, ticks, without)


DRIFT_AT, ZERO_AT, ZERO_WINDOW, AFTER = 4.0, 7.0, 0.5, 4.0   # s


@pytest.mark.parametrize('seed', [1, 2, 3, 4, 5])
def test_zero_after_every_gauge_drifted_rebases_the_monitor(setup, seed):
    robot, arm, cal, steps = setup
    # Pushes, every gauge drifts, at rest without contact (where ~/zero is called), pushes.
    rest = ZERO_AT - DRIFT_AT - 1.0
    routine = steps[:9] + [Hold(rest + ZERO_WINDOW + 1.0)] + steps[9:]
    begin = sum(s.duration for s in steps[:9])
    zero_at = begin + rest + ZERO_WINDOW
    drift = drift_of_every_gauge(arm.noise, begin - 1.0, np.random.default_rng([seed, 8]))

    def zero(t, estimator, monitor, records):
        if abs(t - zero_at) < 0.5 / RATE:
            window = [r for r in records if r[0] >= t - ZERO_WINDOW]
            zero = GaugeZero(estimator)
            zero.apply(zero.measure(np.mean([r[2] for r in window], axis=0),
                                    np.mean([r[3] for r in window], axis=0), None))
            monitor.rebase()

    records, _ = replay(setup, zero_at + AFTER, drift, seed=seed, before=zero,
                        steps=routine)
    ticks = [k for k, (t, r, *_) in enumerate(records) if t >= zero_at]
    assert all(records[k][1].publish for k in ticks)
    oracle = solve_error(WrenchEstimator(robot, arm.oracle_calibration()), records, ticks)
    assert published_error(records, ticks) < 1.25 * oracle
