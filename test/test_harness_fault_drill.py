"""
The fault drill over DDS (harness/fault_drill.py), short: the estimator as a user runs it.

The drill feeds the arm's full dynamics with the driver's velocities, so the node runs in
its default configuration (dynamics full, monitor excluding); a drill whose gauges lacked
the motion's loads once gave dozens of false alarms here and nobody saw it.
"""
import math

import pytest

from torque_calib_ros.harness import fault_drill

pytestmark = [pytest.mark.ros, pytest.mark.slow]

# s: the routine's own time (the drill starts it once the estimator answers), so the two
# faults land on the same phases in every run. Offline (the core monitor on the same
# ticks), s4 without the others at 17-19 s (the bias) 0.84x all eight, at 21.5-23.5 s (the
# stuck) 1.06x; the old start, 10 s, put the bias where the others see the wrench 3.3x worse.
CLEAN = 17.0
SENSOR = 3     # s4
# Then a stuck link gauge moving again as a joint sensor jumps, and a stuck joint gauge as
# a link sensor jumps (issue 26: this silenced the node for good); their second faults
# start at 28 s (in a move, 1.4 rad/s) and 34.5 s (at rest). Started in the faster part of
# that move (4 rad/s), s2 -> upper_arm_bend lists six candidates and publishes 12 %
# (docs/reliability.md, "Fault sequences and re-admission").
SEQUENCES = ((7, 0), (1, 6))


@pytest.fixture(scope='module')
def drilled(tmp_path_factory):
    return fault_drill.drill(str(tmp_path_factory.mktemp('fault_drill')), CLEAN,
                             ['bias', 'stuck'], [SENSOR], log=lambda text: None,
                             sequences=SEQUENCES)


def test_a_clean_moving_arm_raises_no_alarm(drilled):
    clean, _, _ = drilled
    assert clean['false_alarms'] == 0
    assert clean['published'] > 0.5 * clean['sent_about']   # the run happened
    # The moves reach the URDF's speed limits: the causal filter's lag is in this figure.
    # Force RMS (per axis): 0.5 N of |F_err| RMS, exactly.
    assert clean['force_rms'] < 0.5 / math.sqrt(3)


def test_each_fault_is_named_alone_excluded_and_readmitted(drilled):
    _, faults, _ = drilled
    assert [f['kind'] for f in faults] == ['bias', 'stuck']
    for f in faults:
        assert f['sensor'] == 's4'
        assert f['named_after_s'] is not None and f['named_after_s'] < 1.0
        assert f['wrong'] == [] and f['excluded'] and f['healed']
        # The others alone against all eight on the same ticks (Table 1's s4 is replaceable
        # at these phases), and against the core's solve of the others on them.
        assert f['ticks'] > 100 and f['error_excluded'] < 3.0 * f['error_clean']
        assert f['error_excluded'] < 1.25 * f['error_without']


def test_a_second_fault_while_the_first_is_out_is_named_and_the_first_comes_back(drilled):
    _, _, runs = drilled
    assert [(r['stuck'], r['biased']) for r in runs] == [('forearm_bend', 's1'),
                                                         ('s2', 'upper_arm_bend')]
    for r in runs:
        assert r['named_after_s'] is not None and r['named_after_s'] < 1.0
        assert r['back_after_s'] is not None and r['back_after_s'] < 1.5
        # ee_wrench goes on (DDS may lose a few best-effort inputs on a loaded machine).
        assert r['published'] > 0.9
        assert r['ticks'] > 100 and r['error'] < 1.25 * r['error_without']
