"""
The fault drill over DDS (harness/fault_drill.py), short: the estimator as a user runs it.

The drill feeds the arm's full dynamics with the driver's velocities, so the node runs in
its default configuration (dynamics full, monitor excluding); a drill whose gauges lacked
the motion's loads once gave dozens of false alarms here and nobody saw it.
"""
import pytest

from torque_calib_ros.harness import fault_drill

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CLEAN = 10.0   # s
SENSOR = 3     # s4


@pytest.fixture(scope='module')
def drilled(tmp_path_factory):
    return fault_drill.drill(str(tmp_path_factory.mktemp('fault_drill')), CLEAN,
                             ['bias', 'stuck'], [SENSOR], log=lambda text: None)


def test_a_clean_moving_arm_raises_no_alarm(drilled):
    clean, _ = drilled
    assert clean['false_alarms'] == 0
    assert clean['published'] > 0.5 * clean['sent_about']   # the run happened
    # The moves reach the URDF's speed limits: the causal filter's lag is in this figure.
    assert clean['force_rms'] < 0.5


def test_each_fault_is_named_alone_excluded_and_readmitted(drilled):
    _, faults = drilled
    assert [f['kind'] for f in faults] == ['bias', 'stuck']
    for f in faults:
        assert f['sensor'] == 's4'
        assert f['named_after_s'] is not None and f['named_after_s'] < 1.0
        assert f['wrong'] == [] and f['excluded'] and f['healed']
        # The others alone against all eight on the same ticks (Table 1's s4 is replaceable).
        assert f['ticks'] > 100 and f['error_excluded'] < 3.0 * f['error_clean']
