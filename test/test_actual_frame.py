"""Eqs. 13-17 and their inverse; Table 1's crosstalk column."""
import numpy as np
import pytest

from torque_calib_ros.core.sensor_model.actual_frame import (actual_frame_covariance,
                                                             actual_frame_from_compliance,
                                                             ActualFrame, axial_sensitivity,
                                                             axis_in_nominal,
                                                             compliance_from_actual_frame,
                                                             nominal_in_actual_rotation)
from torque_calib_ros.core.sensor_model.compliance import crosstalk_percent
from torque_calib_ros.sim.truth import TABLE1, TABLE1_CROSSTALK_PERCENT


def test_table1_crosstalk_column_is_reproduced():
    got = np.array([crosstalk_percent(c) for c in TABLE1])
    np.testing.assert_array_equal(np.round(got), TABLE1_CROSSTALK_PERCENT)


@pytest.mark.parametrize('row', range(len(TABLE1)))
def test_table1_rows_are_stable_under_round_trip(row):
    frame = actual_frame_from_compliance(TABLE1[row])
    assert frame.gamma > 0
    again = actual_frame_from_compliance(compliance_from_actual_frame(frame))
    np.testing.assert_allclose(again.as_vector(), frame.as_vector(), rtol=1e-12, atol=1e-12)
    # The projection keeps C_tau and drops exactly the axial part kappa * gamma * R3.
    c = TABLE1[row]
    r3 = nominal_in_actual_rotation(frame.alpha_x, frame.alpha_y)[2]
    projected = compliance_from_actual_frame(frame)
    np.testing.assert_allclose(projected[3:], c[3:], rtol=1e-12)
    np.testing.assert_allclose(projected[:3] + axial_sensitivity(c) * frame.gamma * r3, c[:3],
                               atol=1e-9)


def test_table1_axial_sensitivity_matches_notes():
    kappa = [axial_sensitivity(c) for c in TABLE1]
    assert abs(kappa[5]) == pytest.approx(0.10, abs=0.005)   # sensor 6
    for k in (0, 1, 3):
        assert 0.005 < abs(kappa[k]) < 0.02


def test_random_frames_round_trip_including_reversed_gauges():
    rng = np.random.default_rng(7)
    for k in range(500):
        ax = rng.uniform(-np.pi, np.pi)        # |ax| > 90 deg: a gauge wired in reverse
        ay = rng.uniform(-1.5, 1.5)
        frame = ActualFrame(rng.uniform(0.1, 1e4), ax, ay, *rng.uniform(-0.2, 0.2, 2))
        back = actual_frame_from_compliance(compliance_from_actual_frame(frame))
        np.testing.assert_allclose(back.as_vector(), frame.as_vector(), rtol=1e-9, atol=1e-12)


def test_reversed_gauge_has_positive_gamma_and_alpha_x_near_180_deg():
    frame = actual_frame_from_compliance([0, 0, 0, 0, 0, -500.0])
    assert frame.gamma == pytest.approx(500.0)
    assert abs(frame.alpha_x) == pytest.approx(np.pi)


def test_printed_eq17_fails_the_round_trip_that_the_corrected_one_passes():
    frame = ActualFrame(1000.0, 0.4, 0.3, 0.02, -0.03)
    cfx, cfy, cfz = compliance_from_actual_frame(frame)[:3]
    ax, ay, g = frame.alpha_x, frame.alpha_y, frame.gamma
    printed = -(cfx * np.cos(ay) + cfy * np.sin(ax) * np.cos(ay)
                + cfz * np.cos(ax) * np.sin(ay)) / g
    assert actual_frame_from_compliance(compliance_from_actual_frame(frame)).l_y == \
        pytest.approx(frame.l_y, abs=1e-15)
    assert abs(printed - frame.l_y) > 1e-3


def test_axis_in_nominal_is_the_actual_z_axis():
    frame = ActualFrame(800.0, 0.2, -0.1, 0.03, 0.05)
    r = nominal_in_actual_rotation(frame.alpha_x, frame.alpha_y)
    direction, point = axis_in_nominal(frame)
    # The actual frame's origin and z axis, mapped into nominal coordinates: p = R^T (0 - t).
    t = np.array([frame.l_x, frame.l_y, 0.0])
    np.testing.assert_allclose(point, r.T @ -t)
    np.testing.assert_allclose(direction, r.T @ [0, 0, 1.0])
    # Any force applied on the actual axis reads zero; a pure moment along it reads gamma.
    c = compliance_from_actual_frame(frame)
    for f in np.random.default_rng(0).normal(size=(5, 3)):
        for s in (-0.3, 0.0, 0.7):
            at = point + s * direction
            assert c @ np.concatenate([f, np.cross(at, f)]) == pytest.approx(0.0, abs=1e-9)
    assert c @ np.concatenate([np.zeros(3), direction]) == pytest.approx(frame.gamma)


def test_frame_covariance_matches_monte_carlo():
    rng = np.random.default_rng(3)
    c = TABLE1[3]
    cov = np.diag((0.01 * np.abs(c) + 0.5) ** 2)
    draws = np.array([actual_frame_from_compliance(rng.multivariate_normal(c, cov)).as_vector()
                      for _ in range(4000)])
    predicted = np.sqrt(np.diag(actual_frame_covariance(c, cov)))
    np.testing.assert_allclose(draws.std(axis=0), predicted, rtol=0.1)
