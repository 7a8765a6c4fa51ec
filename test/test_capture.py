"""Still periods and averaged samples (the calibrate node's capture logic), without ROS."""
import numpy as np
import pytest

from torque_calib_ros.core.calibration.capture import AutoCapture
from torque_calib_ros.core.contact.still_periods import StillPeriods
from torque_calib_ros.core.model.segments import Segmenter, SegmentRule
from torque_calib_ros.core.model.stillness import (mean_uncertainty, MIN_SAMPLES, StillAverage,
                                                   StillDetector, StillMean)

RATE = 100.0   # Hz of the synthetic streams
STILL_VELOCITY = 0.01


def feed(capture, t0, seconds, q, speed=0.0, readings=(1.0, 2.0), use_velocity=True):
    """Joint states and paired gauges at RATE from t0; q moves at `speed` along joint 0."""
    samples = []
    for k in range(int(seconds * RATE)):
        t = t0 + k / RATE
        positions = np.array(q, dtype=float) + [speed * (t - t0), 0.0]
        capture.joint_state(t, t, positions, [speed, 0.0] if use_velocity else None)
        capture.gauge(t, t, positions, np.asarray(readings, dtype=float))
        sample = capture.poll(t)
        if sample is not None:
            samples.append(sample)
    return samples


def test_one_sample_per_still_period_averaged_over_the_window():
    capture = AutoCapture(STILL_VELOCITY, still_time=0.5, average_window=0.2)
    assert feed(capture, 0.0, 0.3, [0, 0], speed=1.0) == []     # moving
    samples = feed(capture, 0.3, 2.0, [0.3, 0.0])                 # still for 2 s
    assert len(samples) == 1
    s = samples[0]
    assert s.count == pytest.approx(0.2 * RATE, abs=1)
    assert s.readings == pytest.approx([1.0, 2.0])
    assert s.positions == pytest.approx([0.3, 0.0])
    assert 0.3 + 0.3 <= s.stamp <= 0.3 + 0.5
    feed(capture, 2.3, 0.2, [0.3, 0.0], speed=1.0)               # moves again
    assert len(feed(capture, 2.5, 1.0, [0.5, 0.0])) == 1           # next still period


def test_speed_from_position_differences_when_no_velocities():
    detector = StillDetector(STILL_VELOCITY)
    segments = Segmenter(SegmentRule.default(2))

    def update(t, q):
        detector.update(t, q, None, segments.update(t, q))
    update(0.0, [0.0, 0.0])
    update(0.1, [0.01, 0.0])
    assert detector.speed == pytest.approx(0.1) and detector.still_since is None
    update(0.2, [0.01, 0.0])
    assert detector.still_since == 0.2
    capture = AutoCapture(STILL_VELOCITY, still_time=0.3, average_window=0.2)
    assert len(feed(capture, 0.0, 1.0, [0, 0], use_velocity=False)) == 1


def test_a_load_change_waits_for_the_next_pose():
    """Setting load_mass, then load_com a while later, must not record a half-changed load."""
    capture = AutoCapture(STILL_VELOCITY, still_time=0.5, average_window=0.4)
    assert len(feed(capture, 0.0, 1.0, [0, 0], readings=(1.0, 1.0))) == 1
    capture.load_changed(1.0)                                  # load_mass set
    assert feed(capture, 1.0, 3.0, [0, 0], readings=(5.0, 5.0)) == []
    capture.load_changed(4.0)                                  # load_com set 3 s later
    assert feed(capture, 4.0, 2.0, [0, 0], readings=(5.0, 5.0)) == []
    feed(capture, 6.0, 0.2, [0, 0], speed=0.5)                # the arm moves to a new pose
    samples = feed(capture, 6.2, 1.0, [0.3, 0], readings=(7.0, 7.0))
    assert len(samples) == 1
    assert samples[0].readings == pytest.approx([7.0, 7.0])   # nothing from before the change


def test_a_manual_capture_is_the_still_period_s_sample():
    capture = AutoCapture(STILL_VELOCITY, still_time=0.5, average_window=0.1)
    feed(capture, 0.0, 0.3, [0, 0])
    assert capture.capture_now(0.3) is not None
    assert feed(capture, 0.3, 1.0, [0, 0]) == []              # no second sample of this pose


def test_capture_now_takes_the_last_window_even_when_moving():
    capture = AutoCapture(STILL_VELOCITY, still_time=0.5, average_window=0.1)
    assert capture.capture_now(0.0) is None
    feed(capture, 0.0, 0.5, [0, 0], speed=0.5)
    sample = capture.capture_now(0.5)
    assert sample.count >= MIN_SAMPLES and sample.speed == pytest.approx(0.5)


def test_mean_uncertainty_of_white_noise_is_sigma_over_root_n():
    rng = np.random.default_rng(3)
    values = rng.normal(0.0, [1.0, 0.1], (400, 2))
    np.testing.assert_allclose(mean_uncertainty(values), [1.0 / 20, 0.1 / 20], rtol=0.1)


def test_mean_uncertainty_counts_correlated_noise_fewer_times():
    rng = np.random.default_rng(4)
    rho, n = 0.9, 4000
    noise = np.zeros(n)
    for k in range(1, n):
        noise[k] = rho * noise[k - 1] + rng.normal()
    # The AR(1) mean has variance sigma^2 / n * (1 + rho) / (1 - rho).
    sigma = 1.0 / np.sqrt(1 - rho**2)
    expected = sigma / np.sqrt(n) * np.sqrt((1 + rho) / (1 - rho))
    assert mean_uncertainty(noise[:, None])[0] == pytest.approx(expected, rel=0.25)
    assert mean_uncertainty(np.ones((10, 1)))[0] == 0.0


def test_the_averager_gives_the_hand_computed_means():
    """StillAverage: the window's mean (with its noise) and the whole run's, by hand."""
    average = StillAverage(0.25, min_samples=3)
    rows = [(0.0, [0.0, 1.0], [1.0], 10.0, 0.5), (0.1, [1.0, 2.0], [3.0], 10.1, 0.1),
            (0.2, [2.0, 4.0], [5.0], 10.2, 0.2), (0.3, [4.0, 8.0], [10.0], 10.3, 0.3)]
    for t, q, z, stamp, speed in rows:
        average.add(t, q, z, stamp, speed)
    recent = average.recent(0.3)     # t >= 0.05: the last three
    assert recent.count == 3 and (recent.start, recent.end) == (0.1, 0.3)
    assert recent.positions == pytest.approx([7.0 / 3.0, 14.0 / 3.0])
    assert recent.readings == pytest.approx([6.0])
    assert recent.stamp == pytest.approx(10.2) and recent.speed == 0.3
    # Centred 3, 5, 10: -3, -1, 4; variance 26/3; lag-1 product mean -1/2, so rho 0:
    # sqrt(26/3 * 3/2 / 3) = sqrt(13/3).
    assert recent.noise == pytest.approx([np.sqrt(13.0 / 3.0)])
    total = average.total()          # all four, from the running sums
    assert total.count == 4 and (total.start, total.end) == (0.0, 0.3)
    assert total.positions == pytest.approx([1.75, 3.75]) and total.readings == [4.75]
    assert total.speed == 0.5 and total.stamp is None and total.noise is None
    assert average.recent(0.3, since=0.15) is None          # two: fewer than min_samples
    average.clear()
    assert average.total() is None and average.recent() is None


def test_capture_and_still_periods_average_alike():
    """The calibrate node's sample and ~/zero's window and periods: the same means."""
    capture = AutoCapture(STILL_VELOCITY, still_time=0.2, average_window=0.25)
    periods = StillPeriods(STILL_VELOCITY, min_duration=0.25, keep=3)
    segments = Segmenter(SegmentRule.default(2))
    q = np.array([0.2, -0.1])
    for t, z in ((0.0, 1.0), (0.1, 3.0), (0.2, 5.0), (0.3, 10.0)):
        capture.joint_state(t, t, q, [0.0, 0.0])
        capture.gauge(t, t, q, np.array([z, 2.0 * z]))
        periods.joint_state(t, q, [0.0, 0.0], segments.update(t, q))
        periods.add(t, q, [z, 2.0 * z])
    sample, window = capture.capture_now(0.3), periods.recent()
    for mean in (sample, window):
        assert isinstance(mean, StillMean) and mean.count == 3
        assert mean.readings == pytest.approx([6.0, 12.0])
        assert mean.positions == pytest.approx(q)
    (period,) = periods.recent_periods()
    assert period.count == 4 and period.readings == pytest.approx([4.75, 9.5])
