"""Eq. 22-23 and the compliance model: conventions, J', weighting, damping, uncertainty."""
from conftest import ARM_URDF, make_truth_arm, TILTED_GRAVITY
import numpy as np
import pytest

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import actual_frame_jacobian, WrenchEstimator
from torque_calib_ros.core.sensor_model.actual_frame import sensing_row
from torque_calib_ros.sim import truth

POSE = np.array([0.3, -1.1, 1.4, -0.8, 1.2, 0.4])


@pytest.fixture(scope='module')
def arm(layout):
    return make_truth_arm(ARM_URDF, layout, TILTED_GRAVITY, seed=4)


def test_jacobian_in_actual_frames_equals_the_projected_compliance_rows(arm):
    """J'^T F (eq. 22) is the torque about each actual axis: e_i . X_i F."""
    robot, truth_arm = arm
    est = WrenchEstimator(robot, truth_arm.oracle_calibration(), model='actual_frame')
    kin = est.loads.evaluate(robot.configuration(POSE))   # Pinocchio's: the oracle
    a = est.linear_system(POSE, np.zeros(len(est.sensor_names))).a
    rows = np.stack([sensing_row(s.frame) for s in truth_arm.oracle_calibration().sensors])
    np.testing.assert_allclose(a, np.einsum('ij,ijk->ik', rows, kin.wrench_maps()), atol=1e-12)


def test_jacobian_column_is_the_twist_of_a_rotation_about_the_axis():
    direction = np.array([[0.0, 0.0, 1.0]])
    jac = actual_frame_jacobian(direction, np.array([[1.0, 0.0, 0.0]]), np.array([1.0, 2.0, 0.0]))
    np.testing.assert_allclose(jac[:, 0], [-2.0, 0.0, 0.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize('model', ['actual_frame', 'compliance'])
def test_a_push_on_the_tool_is_reported_as_that_push(arm, model):
    """Convention: the wrench the environment applies ON the tool, ee axes, SI."""
    robot, truth_arm = arm
    est = WrenchEstimator(robot, truth_arm.oracle_calibration(), model=model)
    for wrench in np.eye(6) * [4.0, 4.0, 4.0, 0.3, 0.3, 0.3]:
        z = truth_arm.readings(POSE, wrench_ee=wrench)
        np.testing.assert_allclose(est.estimate(POSE, z).wrench, wrench, atol=1e-8)


def test_base_frame_is_the_same_wrench_in_base_axes(arm):
    robot, truth_arm = arm
    cal = truth_arm.oracle_calibration()
    ee = WrenchEstimator(robot, cal, frame='ee')
    base = WrenchEstimator(robot, cal, frame='base')
    wrench = np.array([1.0, -2.0, 3.0, 0.1, 0.2, -0.3])
    z = truth_arm.readings(POSE, wrench_ee=wrench)
    kin = ee.loads.evaluate(robot.configuration(POSE))
    np.testing.assert_allclose(base.estimate(POSE, z).wrench, kin.base_from_ee(wrench), atol=1e-8)
    # Gravity on a hanging 1 kg mass reads as m g in base axes: down on the tool.
    z = truth_arm.readings(POSE, load_kg=1.0)
    np.testing.assert_allclose(base.estimate(POSE, z).wrench[:3], TILTED_GRAVITY, atol=1e-8)


def test_force_only_mode_ignores_moments_it_cannot_see(arm):
    robot, truth_arm = arm
    est = WrenchEstimator(robot, truth_arm.oracle_calibration(), force_only=True)
    z = truth_arm.readings(POSE, wrench_ee=[2.0, -1.0, 3.0, 0.0, 0.0, 0.0])
    got = est.estimate(POSE, z)
    np.testing.assert_allclose(got.wrench, [2.0, -1.0, 3.0, 0, 0, 0], atol=1e-8)
    assert np.all(got.covariance[3:, 3:] == 0)


def test_covariance_matches_the_scatter_of_repeated_estimates(arm):
    robot, truth_arm = arm
    est = WrenchEstimator(robot, truth_arm.oracle_calibration(), model='compliance')
    rng = np.random.default_rng(9)
    wrench = np.array([1.0, 2.0, -1.0, 0.0, 0.1, 0.0])
    draws = np.array([est.estimate(POSE, truth_arm.readings(POSE, wrench_ee=wrench,
                                                            rng=rng)).wrench
                      for _ in range(3000)])
    predicted = np.sqrt(np.diag(est.estimate(POSE, truth_arm.readings(POSE)).covariance))
    np.testing.assert_allclose(draws.std(axis=0), predicted, rtol=0.08)


def test_weighting_favours_the_quiet_sensors(arm):
    robot, truth_arm = arm
    cal = truth_arm.oracle_calibration()
    noisy = 3
    truth_arm.noise[noisy] *= 50.0
    cal.sensors[noisy].residual_rms *= 50.0
    rng = np.random.default_rng(1)
    weighted = WrenchEstimator(robot, cal, model='compliance')
    cal_equal = truth_arm.oracle_calibration()
    for s in cal_equal.sensors:
        s.residual_rms = 1.0
    equal = WrenchEstimator(robot, cal_equal, model='compliance')
    errors = {'weighted': [], 'equal': []}
    for q in truth.random_positions(robot, 200, rng):
        z = truth_arm.readings(q, rng=rng)
        errors['weighted'].append(weighted.estimate(q, z).wrench[:3])
        errors['equal'].append(equal.estimate(q, z).wrench[:3])
    truth_arm.noise[noisy] /= 50.0
    rms = {k: np.sqrt(np.mean(np.square(v))) for k, v in errors.items()}
    assert rms['weighted'] < 0.5 * rms['equal']


def test_singular_pose_is_damped_and_reported(arm):
    robot, truth_arm = arm
    cal = truth_arm.oracle_calibration()
    stretched = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    free = WrenchEstimator(robot, cal, max_condition=1e12).estimate(
        stretched, truth_arm.readings(stretched))
    damped = WrenchEstimator(robot, cal, max_condition=10.0).estimate(
        stretched, truth_arm.readings(stretched))
    assert damped.condition == pytest.approx(free.condition)
    assert damped.damped and not free.damped
    assert np.trace(damped.covariance) < np.trace(free.covariance)


def test_bad_readings_are_refused_by_name(arm):
    robot, truth_arm = arm
    est = WrenchEstimator(robot, truth_arm.oracle_calibration())
    with pytest.raises(InputError, match='expected 8 gauge readings, got 7'):
        est.estimate(POSE, np.zeros(7))
    with pytest.raises(InputError, match='gauge readings contain NaN'):
        est.estimate(POSE, np.r_[np.nan, np.zeros(7)])
    with pytest.raises(InputError, match='expected 6 joint positions'):
        est.estimate(POSE[:5], np.zeros(8))


def test_base_frame_moment_can_be_about_the_base_origin(arm):
    """ROS meaning of a WrenchStamped in base_link: moment about base_link's origin."""
    robot, truth_arm = arm
    cal = truth_arm.oracle_calibration()
    about_ee = WrenchEstimator(robot, cal, frame='base')
    about_base = WrenchEstimator(robot, cal, frame='base', moment_about='frame')
    z = truth_arm.readings(POSE, wrench_ee=[1.0, -2.0, 3.0, 0.1, 0.2, -0.3])
    a, b = about_ee.estimate(POSE, z).wrench, about_base.estimate(POSE, z).wrench
    p_e = about_ee.loads.evaluate(robot.configuration(POSE)).ee_position
    np.testing.assert_allclose(b[:3], a[:3])
    np.testing.assert_allclose(b[3:], a[3:] + np.cross(p_e, a[:3]), atol=1e-10)
    ee = WrenchEstimator(robot, cal, moment_about='frame').estimate(POSE, z).wrench
    np.testing.assert_allclose(ee, WrenchEstimator(robot, cal).estimate(POSE, z).wrench)


def test_joint_positions_far_outside_the_limits_are_refused(arm):
    robot, truth_arm = arm
    est = WrenchEstimator(robot, truth_arm.oracle_calibration())
    with pytest.raises(InputError, match='joint elbow_joint at 1e\\+300 is outside its limits'):
        est.estimate(np.r_[0.0, 0.0, 1e300, 0.0, 0.0, 0.0], np.zeros(8))
    est.estimate(np.r_[0.0, 0.0, np.pi + 0.1, 0.0, 0.0, 0.0], np.zeros(8))   # overtravel is fine
