"""Still periods, the low-pass filter and the at-rest check: the estimator's ROS-free helpers."""
import math

import numpy as np
import pytest

from torque_calib_ros.core.contact.lowpass import LowPass
from torque_calib_ros.core.contact.rest_check import RestCheck
from torque_calib_ros.core.contact.still_periods import StillPeriods
from torque_calib_ros.core.model.segments import Segmenter, SegmentRule


def test_lowpass_step_response_is_first_order_at_any_rate():
    for rate in (100.0, 1000.0):
        f = LowPass(cutoff_hz=2.0, max_gap=1.0)
        f.update(0.0, [0.0])
        t, y = 0.0, None
        while t < 0.1 - 1e-12:
            t += 1.0 / rate
            y = f.update(t, [1.0])[0]
        assert y == pytest.approx(1.0 - math.exp(-2.0 * math.pi * 2.0 * 0.1), rel=1e-9)


def test_lowpass_starts_over_after_a_gap_or_time_going_back():
    f = LowPass(cutoff_hz=1.0, max_gap=0.1)
    f.update(0.0, [0.0, 0.0])
    assert f.update(0.5, [3.0, 4.0]).tolist() == [3.0, 4.0]
    assert f.update(0.4, [1.0, 1.0]).tolist() == [1.0, 1.0]
    assert f.update(0.4, [9.0, 9.0]).tolist() == [1.0, 1.0]   # same time: no step


class Periods(StillPeriods):
    """StillPeriods with the Segmenter a stream of its joint states would give it."""

    def __init__(self, joints, **kwargs):
        super().__init__(**kwargs)
        self.segments = Segmenter(SegmentRule.default(joints))


def feed(periods, t0, seconds, q, z, rate=100.0, velocity=0.0):
    for k in range(int(seconds * rate)):
        t = t0 + k / rate
        periods.joint_state(t, q, [velocity] * len(q), periods.segments.update(t, q))
        periods.add(t, q, z)
    return t0 + seconds


def test_still_periods_are_averaged_and_the_most_recent_kept():
    periods = Periods(2, still_velocity=0.01, min_duration=0.5, keep=3)
    t = 0.0
    for k in range(5):
        t = feed(periods, t, 0.2, [k, 0.0], [0.0], velocity=1.0)   # moving
        t = feed(periods, t, 0.3 if k == 2 else 1.0, [k, 0.0], [10.0 * k])
    means = periods.recent_periods()
    # Pose 2 was still for 0.3 s only: not a period; the current one (4) counts.
    assert [m.readings[0] for m in means] == [10.0, 30.0, 40.0]
    assert means[-1].count == 100
    recent = periods.recent()
    assert recent.readings[0] == 40.0 and recent.end - recent.start == pytest.approx(0.5)


def test_no_recent_window_while_moving_or_not_still_long_enough():
    periods = Periods(1, still_velocity=0.01, min_duration=0.5, keep=3)
    t = feed(periods, 0.0, 0.3, [0.0], [1.0])
    assert periods.recent() is None and periods.recent_periods() == []
    feed(periods, t, 0.1, [0.0], [1.0], velocity=0.5)
    assert periods.recent() is None and periods.still.still_since is None


def test_rest_check_warns_only_when_still_long_and_far_from_zero():
    check = RestCheck(hold_time=3.0, threshold=5.0)
    cov = np.eye(6) * 0.01**2
    for k in range(400):
        check.add(10.0, np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0]), cov)
    assert check.finding(12.0, 10.0) is None          # still for 2 s only
    found = check.finding(13.5, 10.0)
    assert found.sigmas == pytest.approx(30.0) and found.force == pytest.approx(0.3)
    assert 'call ~/zero' in found.text() and 'payload not set' in found.text()
    check.add(None, np.zeros(6), cov)                  # the arm moved
    assert check.finding(20.0, None) is None
    for k in range(400):
        check.add(30.0, np.full(6, 0.01), cov)          # 2.4 sigma: noise
    assert check.finding(40.0, 30.0) is None
