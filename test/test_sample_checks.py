"""One definition of the estimator's input checks: one sample and N give the same messages."""
from conftest import ARM_URDF
import numpy as np
import pytest

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.sample_checks import SampleChecks
from torque_calib_ros.core.model.robot import Robot


@pytest.fixture(scope='module')
def checks():
    # Sensor 1 unusable: its reading is not checked.
    return SampleChecks(Robot.from_file(ARM_URDF), 4, np.array([0, 2, 3]))


@pytest.mark.parametrize('position, reading, message', [
    (0.0, np.nan, 'gauge readings contain NaN or inf'),
    (np.inf, 0.0, 'joint positions contain NaN or inf'),
    (1e300, 0.0, 'joint elbow_joint at 1e\\+300 is outside its limits')])
def test_one_sample_and_many_name_the_same_fault(checks, position, reading, message):
    q, z = np.zeros(6), np.zeros(4)
    q[2], z[3] = position, reading
    with pytest.raises(InputError, match=f'^{message}'):
        checks.inputs(q, z)
    many_q, many_z = np.zeros((5, 6)), np.zeros((5, 4))
    many_q[3], many_z[3] = q, z
    with pytest.raises(InputError, match=f'^sample 3: {message}'):
        checks.inputs(many_q, many_z, 5)


def test_shapes_unusable_readings_and_motion(checks):
    with pytest.raises(InputError, match='^expected 4 gauge readings, got 3$'):
        checks.inputs(np.zeros(6), np.zeros(3))
    with pytest.raises(InputError, match=r'^expected 2 x 6 joint positions, got shape \(2, 5\)'):
        checks.inputs(np.zeros((2, 5)), np.zeros((2, 4)), 2)
    q, z = checks.inputs([0.0] * 6, [0.0, np.nan, 0.0, 0.0])
    assert q.dtype == float and np.isnan(z[1])
    assert checks.motion(None, 'velocities') is None
    with pytest.raises(InputError, match='^sample 1: joint accelerations contain NaN'):
        checks.motion([[0.0] * 6, [np.nan] * 6], 'accelerations', 2)
    with pytest.raises(InputError, match='^expected 6 joint velocities, got 5$'):
        checks.motion(np.zeros(5), 'velocities')


def test_inf_on_a_continuous_joint_is_refused():
    # Its limits are infinite: inf is within them, and is still no position.
    from test_estimation_many import odd_joints_urdf
    robot = Robot(odd_joints_urdf())
    assert np.isinf(robot.position_limits()[1][2])   # the continuous elbow
    checks = SampleChecks(robot, 4, slice(None))
    q = np.zeros(6)
    q[2] = np.inf
    with pytest.raises(InputError, match='^joint positions contain NaN or inf$'):
        checks.inputs(q, np.zeros(4))
    # A strided view is read as the values it shows.
    wide = np.zeros((6, 2))
    wide[:, 0] = 0.1
    assert np.array_equal(checks.inputs(wide[:, 0], np.zeros(4))[0], np.full(6, 0.1))
