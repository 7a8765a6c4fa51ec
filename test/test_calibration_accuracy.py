"""
Parameter recovery against known truth, and wrench error against an oracle.

The synthetic arm has non-z and negative joint axes, a tilted mount, link masses, reversed
gauges, the weight at two points plus unloaded samples, and sensor noise.
"""
from conftest import make_truth_arm, MIXED_AXES_URDF, SENSORS, TILTED_GRAVITY, TWO_POINT_LOADS
import numpy as np
import pytest

from torque_calib_ros.core.calibration.fit import fit_calibration, fit_sensor, theoretical_loads
from torque_calib_ros.core.estimation import estimation_many
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import LoadModel
from torque_calib_ros.core.sensor_model.actual_frame import (actual_frame_from_compliance,
                                                             axis_in_nominal)
from torque_calib_ros.sim import truth

POSES = 200
VALIDATION = 300


def axis_errors(true_frame, frame):
    """Angle [rad] between the axes and distance [m] of the fitted axis from the true line."""
    d_true, p_true = axis_in_nominal(true_frame)
    d, p = axis_in_nominal(frame)
    angle = float(np.arccos(np.clip(d_true @ d, -1.0, 1.0)))
    offset = p - p_true
    return angle, float(np.linalg.norm(offset - (offset @ d_true) * d_true))


def calibrated(axial, seed):
    layout = load_layout(SENSORS)
    robot, arm = make_truth_arm(MIXED_AXES_URDF, layout, TILTED_GRAVITY, seed, axial=axial)
    rng = np.random.default_rng(seed + 100)
    samples = truth.calibration_samples(arm, truth.random_positions(robot, POSES, rng),
                                        TWO_POINT_LOADS, rng)
    return robot, arm, fit_calibration(robot, layout, samples)


def force_rms(robot, arm, estimator, seed):
    rng = np.random.default_rng(seed)
    positions = truth.random_positions(robot, VALIDATION, rng)
    wrenches = truth.random_wrenches(VALIDATION, rng, max_force=5.0, max_moment=0.5)
    errors = [estimator.estimate(q, arm.readings(q, wrench_ee=w, rng=rng)).wrench[:3] - w[:3]
              for q, w in zip(positions, wrenches)]
    return estimation_many.force_rms(errors)


@pytest.fixture(scope='module')
def with_axial():
    return calibrated(axial=0.04, seed=11)


@pytest.fixture(scope='module')
def without_axial():
    return calibrated(axial=0.0, seed=12)


@pytest.mark.parametrize('case', ['with_axial', 'without_axial'])
def test_actual_frames_are_recovered(case, request):
    robot, arm, cal = request.getfixturevalue(case)
    assert all(s.identifiable for s in cal.sensors), [s.reason for s in cal.sensors]
    for s, true in zip(cal.sensors, arm.sensors):
        true_frame = actual_frame_from_compliance(true.compliance)
        angle, line = axis_errors(true_frame, s.frame)
        assert s.frame.gamma == pytest.approx(true_frame.gamma, rel=0.01), s.spec.name
        assert np.rad2deg(angle) < 0.5, s.spec.name
        assert line < 0.002, s.spec.name


def test_reported_uncertainty_is_honest():
    """Errors of every actual-frame parameter, over noise re-runs, scale as the std written."""
    layout = load_layout(SENSORS)
    robot, arm = make_truth_arm(MIXED_AXES_URDF, layout, TILTED_GRAVITY, seed=13)
    rng = np.random.default_rng(14)
    clean = truth.calibration_samples(arm, truth.random_positions(robot, 60, rng),
                                      TWO_POINT_LOADS, rng=None)
    load_model = LoadModel(robot, layout)
    loads = theoretical_loads(load_model, clean)
    true = np.stack([actual_frame_from_compliance(s.compliance).as_vector() for s in arm.sensors])
    standardised = []
    for _ in range(60):
        noisy = clean.readings + rng.normal(0.0, arm.noise, clean.readings.shape)
        fits = [fit_sensor(spec, loads[:, k], noisy[:, k])
                for k, spec in enumerate(load_model.layout.sensors)]
        error = np.stack([f.frame.as_vector() for f in fits]) - true
        error[:, 1:3] = (error[:, 1:3] + np.pi) % (2 * np.pi) - np.pi
        standardised.append(error / np.stack([f.frame_std for f in fits]))
    rms = np.sqrt(np.mean(np.square(standardised), axis=0))
    assert np.all((rms > 0.6) & (rms < 1.5)), rms


def test_compliance_and_auto_models_match_the_oracle_with_axial_sensitivity(with_axial):
    robot, arm, cal = with_axial
    oracle = force_rms(robot, arm, WrenchEstimator(robot, arm.oracle_calibration()), 5)
    assert cal.model == 'compliance'   # auto saw the axial terms in held-out error
    for model in ('compliance', None):
        assert force_rms(robot, arm, WrenchEstimator(robot, cal, model=model), 5) \
            < 1.25 * oracle
    # The paper's projection drops the axial terms and pays for it.
    assert force_rms(robot, arm, WrenchEstimator(robot, cal, model='actual_frame'), 5) \
        > 2.0 * oracle


def test_actual_frame_model_matches_the_oracle_without_axial_sensitivity(without_axial):
    robot, arm, cal = without_axial
    assert cal.model == 'actual_frame'   # a tie: auto keeps the simpler model
    oracle = force_rms(robot, arm, WrenchEstimator(robot, arm.oracle_calibration()), 6)
    got = force_rms(robot, arm, WrenchEstimator(robot, cal, model='actual_frame'), 6)
    assert got < 1.25 * oracle
