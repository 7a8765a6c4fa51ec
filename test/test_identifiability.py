"""The two physical traps are reported in words and never written as numbers."""
from conftest import ARM_URDF, make_truth_arm, TILTED_GRAVITY, TWO_POINT_LOADS
import numpy as np
import pytest

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.model.robot import STANDARD_GRAVITY
from torque_calib_ros.core.sensor_model.compliance import fit_compliance
from torque_calib_ros.sim import truth
import yaml


def fit(layout, gravity, loads, seed=21):
    robot, arm = make_truth_arm(ARM_URDF, layout, gravity, seed)
    rng = np.random.default_rng(seed)
    samples = truth.calibration_samples(arm, truth.random_positions(robot, 80, rng), loads, rng)
    return robot, fit_calibration(robot, layout, samples)


def by_name(cal, name):
    return [s for s in cal.sensors if s.spec.name == name][0]


def test_base_yaw_on_an_upright_robot_asks_to_tilt_the_mount(layout, tmp_path):
    robot, cal = fit(layout, STANDARD_GRAVITY, TWO_POINT_LOADS)
    s1 = by_name(cal, 's1')
    assert not s1.identifiable
    assert 'tilt the mount' in s1.reason and 'gravity vector' in s1.reason
    # Horizontal pitch axes never see axial force either; the 5-parameter constraint still
    # fixes their frames, and the file says what was assumed.
    for name in ('s2', 's3', 's4'):
        assert by_name(cal, name).identifiable
        assert 'axial sensitivity assumed zero' in by_name(cal, name).note
        assert by_name(cal, name).axial_sensitivity is None
    path = tmp_path / 'cal.yaml'
    write_calibration(path, cal)
    doc = [s for s in yaml.safe_load(path.read_text())['sensors'] if s['name'] == 's1'][0]
    for key in ('gamma', 'alpha_x', 'alpha_y', 'l_x', 'l_y', 'compliance', 'bias'):
        assert doc[key] is None, key
    assert doc['identifiable'] is False and 'tilt' in doc['reason']
    estimator = WrenchEstimator(robot, read_calibration(path), force_only=True)
    assert 's1' in estimator.dropped and 's1' not in [estimator.sensor_names[k]
                                                      for k in estimator.usable]


def test_last_wrist_sensor_with_one_load_point_asks_for_a_second_point(layout):
    _, cal = fit(layout, TILTED_GRAVITY, [(0.5, (0.03, 0.0, 0.05))])
    s6 = by_name(cal, 's6')
    assert not s6.identifiable
    assert s6.rank < 7
    assert 'two or more points' in s6.reason
    assert by_name(cal, 's5').identifiable   # wrist_3 turns the weight around it


def test_all_sensors_identifiable_with_tilt_and_two_points(layout):
    _, cal = fit(layout, TILTED_GRAVITY, TWO_POINT_LOADS)
    assert [s.spec.name for s in cal.sensors if not s.identifiable] == []


def test_a_dead_gauge_is_refused_with_a_wiring_hint(layout):
    robot, arm = make_truth_arm(ARM_URDF, layout, TILTED_GRAVITY, 3)
    rng = np.random.default_rng(3)
    samples = truth.calibration_samples(arm, truth.random_positions(robot, 60, rng),
                                        TWO_POINT_LOADS, rng)
    samples.readings[:, 3] = rng.normal(100.0, 5.0, len(samples))   # s4 reads only noise
    cal = fit_calibration(robot, layout, samples)
    s4 = by_name(cal, 's4')
    assert not s4.identifiable and 'readings do not follow the load' in s4.reason
    assert s4.frame is None and s4.compliance is None


@pytest.mark.parametrize('tilt_deg', [1e-6, 0.01])
def test_a_mount_tilted_too_little_still_asks_to_tilt(layout, tilt_deg):
    tilt = np.deg2rad(tilt_deg)
    gravity = (0.0, 9.80665 * np.sin(tilt), -9.80665 * np.cos(tilt))
    _, cal = fit(layout, gravity, TWO_POINT_LOADS)
    s1 = by_name(cal, 's1')
    assert not s1.identifiable and 'tilt the mount' in s1.reason, s1.reason


def test_fewer_samples_than_parameters_is_rank_deficient():
    rng = np.random.default_rng(0)
    fit = fit_compliance(rng.normal(size=(5, 6)), rng.normal(size=5))
    assert fit.rank == 5 and fit.null_space.shape == (7, 2)
