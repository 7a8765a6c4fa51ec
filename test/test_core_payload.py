"""Payload identification from static wrenches: recovery, standard errors, refusals."""
from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY, TWO_POINT_LOADS
import numpy as np
import pytest

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.contact.payload import (check_payload_com, check_payload_mass,
                                                   identify_payload, Payload, static_wrenches)
from torque_calib_ros.core.contact.still_periods import PeriodMean
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.sim import truth

SAMPLES_PER_PERIOD = 500   # 1 s at 500 Hz


@pytest.fixture(scope='module')
def fitted():
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    layout = load_layout(SENSORS)
    arm = truth.TruthArm(robot, layout, truth.table1_sensors(0.01, np.random.default_rng(0)))
    rng = np.random.default_rng(1)
    samples = truth.calibration_samples(arm, truth.random_positions(robot, 100, rng),
                                        TWO_POINT_LOADS, rng)
    return robot, arm, fit_calibration(robot, layout, samples)


def periods_of(arm, positions, mass, com, rng, push=None):
    """Mean inputs of still periods: 500 noisy gauge samples per pose averaged."""
    periods = []
    for q in positions:
        z = np.mean([arm.readings(q, wrench_ee=push, load_kg=mass, load_com=com, rng=rng)
                     for _ in range(SAMPLES_PER_PERIOD)], axis=0)
        periods.append(PeriodMean(q, z, SAMPLES_PER_PERIOD, 0.0, 1.0))
    return periods


def synthetic(mass, com, gravity_ee, noise, rng):
    force = mass * gravity_ee
    wrenches = np.hstack([force, np.cross(com, force)])
    cov = np.tile(np.eye(6) * noise**2, (len(wrenches), 1, 1))
    return wrenches + rng.normal(0.0, noise, wrenches.shape), cov


@pytest.mark.parametrize('frame', ['ee', 'base'])
@pytest.mark.parametrize('case', range(4))
def test_mass_and_com_recovered_from_eight_still_poses(fitted, case, frame):
    robot, arm, cal = fitted
    rng = np.random.default_rng([11, case])
    mass = rng.uniform(0.3, 1.5)
    direction = rng.normal(size=3)
    com = direction / np.linalg.norm(direction) * rng.uniform(0.0, 0.1)
    estimator = WrenchEstimator(robot, cal, frame=frame, moment_about='frame')
    periods = periods_of(arm, truth.random_positions(robot, 8, rng), mass, com, rng)
    fit = identify_payload(*static_wrenches(estimator, periods))
    assert abs(fit.mass - mass) < 0.02 * mass
    assert np.linalg.norm(fit.com - com) < 0.005
    assert fit.poses == 8 and fit.spread_deg > 45.0


def test_standard_errors_match_the_scatter_of_repeated_fits():
    rng = np.random.default_rng(3)
    gravity = rng.normal(size=(6, 3))
    gravity *= 9.81 / np.linalg.norm(gravity, axis=1, keepdims=True)
    mass, com = 0.7, np.array([0.02, -0.04, 0.06])
    fits = [identify_payload(*synthetic(mass, com, gravity, 0.02, rng), gravity)
            for _ in range(400)]
    masses = np.array([f.mass for f in fits])
    coms = np.array([f.com for f in fits])
    assert np.std(masses) == pytest.approx(np.mean([f.mass_std for f in fits]), rel=0.2)
    assert np.std(coms, axis=0) == pytest.approx(np.mean([f.com_std for f in fits], axis=0),
                                                 rel=0.2)
    assert np.mean(masses) == pytest.approx(mass, abs=3 * np.std(masses) / 20)


def test_gravity_along_one_ee_direction_is_refused_in_words():
    rng = np.random.default_rng(4)
    down = np.array([0.0, 0.0, -9.81])
    # Rotations about the ee z axis only (and one upside down): gravity stays on one line.
    gravity = np.array([down, down, -down, down + rng.normal(0, 0.05, 3)])
    wrenches, cov = synthetic(0.5, np.array([0.01, 0.02, 0.03]), gravity, 0.01, rng)
    with pytest.raises(InputError, match='gravity was along one ee direction'):
        identify_payload(wrenches, cov, gravity)


def test_fewer_than_three_still_periods_are_refused():
    gravity = np.array([[0.0, 0.0, -9.81], [0.0, -9.81, 0.0]])
    wrenches, cov = synthetic(0.5, np.zeros(3), gravity, 0.01, np.random.default_rng(5))
    with pytest.raises(InputError, match='only 2 still periods seen; .* at least 3'):
        identify_payload(wrenches, cov, gravity)


def test_no_payload_is_refused_not_divided_by_zero():
    gravity = np.array([[0.0, 0.0, -9.81], [0.0, -9.81, 0.0], [9.81, 0.0, 0.0]])
    # A slightly negative weight: what noise gives with nothing on the tool.
    wrenches, cov = synthetic(-0.001, np.zeros(3), gravity, 1e-6, np.random.default_rng(6))
    with pytest.raises(InputError, match='no payload to identify'):
        identify_payload(wrenches, cov, gravity)


@pytest.mark.parametrize('value, message', [
    (-0.1, 'payload_mass must be a number from 0 to 1000 kg, got -0.1'),
    (float('nan'), 'got nan'), (2000.0, 'got 2000.0'), ('1', "got '1'")])
def test_bad_payload_mass(value, message):
    with pytest.raises(InputError, match=message):
        check_payload_mass(value)


@pytest.mark.parametrize('value', [[0.0, 0.1], [0.0, 0.0, float('inf')], [0.0, 'a', 0.0],
                                   0.1, [1, 2, 3]])
def test_bad_payload_com(value):
    with pytest.raises(InputError, match=r'payload_com must be 3 finite numbers \[x, y, z\]'):
        check_payload_com(value)


def test_payload_compensation_leaves_the_contact_wrench(fitted):
    robot, arm, cal = fitted
    estimator = WrenchEstimator(robot, cal)
    payload = Payload(0.8, (0.03, -0.05, 0.07))
    rng = np.random.default_rng(8)
    errors, uncompensated = [], []
    for q, push in zip(truth.random_positions(robot, 50, rng), truth.random_wrenches(50, rng)):
        z = arm.readings(q, wrench_ee=push, load_kg=payload.mass, load_com=payload.com)
        errors.append(estimator.estimate(q, z, payload).wrench[:3] - push[:3])
        uncompensated.append(estimator.estimate(q, z).wrench[:3] - push[:3])
    assert np.sqrt(np.mean(np.square(errors))) < 0.2
    assert np.linalg.norm(uncompensated, axis=1).min() > 0.9 * 0.8 * 9.80665
