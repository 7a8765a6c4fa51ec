"""Still periods and averaged samples (the calibrate node's capture logic), without ROS."""
import numpy as np
import pytest

from torque_calib_ros.core.calibration.capture import AutoCapture, mean_uncertainty, MIN_AVERAGED
from torque_calib_ros.core.model.segments import Segmenter, SegmentRule
from torque_calib_ros.core.model.stillness import StillDetector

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
    assert sample.count >= MIN_AVERAGED and sample.speed == pytest.approx(0.5)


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
