"""The array paths (whole recordings at once) against the per-sample ones they speed up."""
import dataclasses

from conftest import ARM_URDF, make_truth_arm, MIXED_AXES_URDF, TILTED_GRAVITY
import numpy as np
import pinocchio as pin
import pytest

from torque_calib_ros.core.calibration.link_inertia import (_unit_regressor, GravityRegressor,
                                                            identified_bodies)
from torque_calib_ros.core.contact.payload import Payload
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import estimate_still
from torque_calib_ros.core.files.samples import Samples
from torque_calib_ros.core.model.kinematics_many import BatchLoadModel, BLOCK, over_blocks
from torque_calib_ros.core.model.robot import LoadModel, Robot

FIELDS = ('sensor_rotation', 'sensor_position', 'ee_rotation', 'ee_position', 'link_world')


def odd_joints_urdf():
    """arm6 with a continuous elbow about a skew axis and a prismatic wrist_1."""
    text = ARM_URDF.read_text()
    elbow = text.index('<joint name="elbow_joint" type="revolute">')
    text = (text[:elbow] + text[elbow:].replace('type="revolute"', 'type="continuous"', 1)
            .replace('<axis xyz="0 1 0"/>', '<axis xyz="0.6 0.8 0"/>', 1))
    wrist = text.index('<joint name="wrist_1_joint" type="revolute">')
    return (text[:wrist] + text[wrist:].replace('type="revolute"', 'type="prismatic"', 1)
            .replace('lower="-6.283185307" upper="6.283185307"', 'lower="-0.5" upper="0.5"', 1))


def motion(rng, count, joints=6):
    return (rng.uniform(-0.4, 0.4, (count, joints)), rng.uniform(-1, 1, (count, joints)),
            rng.uniform(-3, 3, (count, joints)))


@pytest.mark.parametrize('robot', [
    Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY),
    Robot.from_file(MIXED_AXES_URDF, gravity=TILTED_GRAVITY),
    Robot(odd_joints_urdf(), gravity=TILTED_GRAVITY)], ids=['arm6', 'mixed_axes', 'odd_joints'])
@pytest.mark.parametrize('link_gravity', [True, False])
def test_batch_kinematics_are_the_per_sample_ones(robot, layout, link_gravity):
    if robot.model.joints[4].shortname() == 'JointModelPY':   # carries no torque sensor
        layout = dataclasses.replace(layout, sensors=tuple(s for s in layout.sensors
                                                           if s.name != 's4'))
    loads = LoadModel(robot, layout, link_gravity)
    q, v, a = motion(np.random.default_rng(2), 40)
    for moving in (False, True):
        many = BatchLoadModel(loads).evaluate(q, v if moving else None, a if moving else None)
        for k in range(len(q)):
            one = loads.evaluate(robot.configuration(q[k]), v[k] if moving else None,
                                 a[k] if moving else None)
            for field in FIELDS:
                np.testing.assert_allclose(getattr(many, field)[k], getattr(one, field),
                                           rtol=1e-12, atol=1e-12, err_msg=field)
            np.testing.assert_allclose(many.ee_motion[k], np.stack(
                [one.ee_angular_velocity, one.ee_angular_acceleration, one.ee_acceleration]),
                rtol=1e-12, atol=1e-12)


@pytest.fixture(scope='module')
def arm(layout):
    return make_truth_arm(ARM_URDF, layout, TILTED_GRAVITY, 4, axial=0.05)


@pytest.mark.parametrize('model', ['actual_frame', 'compliance'])
@pytest.mark.parametrize('payload', [None, Payload(0.4, (0.01, 0.02, 0.05))])
@pytest.mark.parametrize('options', [{}, {'frame': 'base', 'moment_about': 'frame'},
                                     {'force_only': True}, {'max_condition': 5.0}])
def test_batch_estimates_are_the_per_sample_ones(arm, model, payload, options):
    robot, truth_arm = arm
    rng = np.random.default_rng(1)
    q, v, a = motion(rng, 60)
    q[0] = 0.0   # the straight arm: a singular pose, so damping is compared too
    estimator = WrenchEstimator(robot, truth_arm.oracle_calibration(), model=model, **options)
    for moving in (False, True):
        vm, am = (v, a) if moving else (None, None)
        z = np.array([truth_arm.readings(q[k], rng=rng, load_kg=0.4, load_com=(0.01, 0.02, 0.05),
                                         velocities=None if vm is None else vm[k],
                                         accelerations=None if am is None else am[k])
                      for k in range(len(q))])
        many = estimator.estimate_many(q, z, payload, vm, am)
        for k in range(len(q)):
            one = estimator.estimate(q[k], z[k], payload, velocities=None if vm is None else vm[k],
                                     accelerations=None if am is None else am[k])
            np.testing.assert_allclose(many.wrench[k], one.wrench, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(many.covariance[k], one.covariance, rtol=1e-9,
                                       atol=1e-9 * np.abs(one.covariance).max())
            assert many.condition[k] == pytest.approx(one.condition, rel=1e-9)
            assert many.damped[k] == one.damped
        assert many.damped.any() == ('max_condition' in options)


def test_blocks_on_threads_are_the_blocks_one_by_one(arm):
    """Many blocks (the first alone, the rest on a thread per core): block by block, bitwise."""
    robot, truth_arm = arm
    estimator = WrenchEstimator(robot, truth_arm.oracle_calibration())
    rng = np.random.default_rng(5)
    q, v, a = motion(rng, 3 * BLOCK + 77)
    z = rng.uniform(-200.0, 200.0, (len(q), 8))
    many = estimator.estimate_many(q, z, None, v, a)
    for start in range(0, len(q), BLOCK):
        block = slice(start, start + BLOCK)
        alone = estimator.estimate_many(q[block], z[block], None, v[block], a[block])
        np.testing.assert_array_equal(many.wrench[block], alone.wrench)
        np.testing.assert_array_equal(many.covariance[block], alone.covariance)
        np.testing.assert_array_equal(many.condition[block], alone.condition)
    for k in rng.choice(len(q), 20, replace=False):
        one = estimator.estimate(q[k], z[k], velocities=v[k], accelerations=a[k])
        np.testing.assert_allclose(many.wrench[k], one.wrench, rtol=1e-9, atol=1e-9)
    order = over_blocks(lambda block: (block.start, block.stop), 5 * BLOCK + 1)
    assert order == [(k * BLOCK, (k + 1) * BLOCK) for k in range(6)]


@pytest.mark.parametrize('model', ['actual_frame', 'compliance'])
@pytest.mark.parametrize('options', [{}, {'force_only': True}])
def test_estimates_on_shared_kinematics_are_estimate_many(arm, model, options):
    """The held-out folds' path: kinematics evaluated once, some sensors not usable."""
    robot, truth_arm = arm
    cal = truth_arm.oracle_calibration()
    cal.sensors[2] = dataclasses.replace(cal.sensors[2], identifiable=False, reason='test')
    estimator = WrenchEstimator(robot, cal, model=model, **options)
    rng = np.random.default_rng(3)
    q = motion(rng, 2100)[0]   # more than a block
    z = rng.uniform(-200.0, 200.0, (len(q), len(cal.sensors)))
    loads = LoadModel(robot, cal.layout_of(), cal.link_gravity, cal.link_inertials)
    kin = BatchLoadModel(loads).evaluate(q)
    rows = rng.permutation(len(q))[:1500]
    shared = estimate_still(estimator, kin.take(rows, slice(None)), q[rows], z[rows])
    alone = estimator.estimate_many(q[rows], z[rows])
    # The same algebra; kinematics evaluated in other blocks differ by rounding only.
    np.testing.assert_allclose(shared.wrench, alone.wrench, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(shared.covariance, alone.covariance, rtol=1e-9,
                               atol=1e-9 * np.abs(alone.covariance).max())
    np.testing.assert_allclose(shared.condition, alone.condition, rtol=1e-9)
    np.testing.assert_array_equal(shared.damped, alone.damped)
    # The folds need the wrenches only: solved without the inverse.
    bare = estimate_still(estimator, kin.take(rows, slice(None)), q[rows], z[rows],
                          covariance=False)
    assert bare.covariance is None
    np.testing.assert_allclose(bare.wrench, shared.wrench, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(bare.damped, shared.damped)


def test_batch_loads_and_gravity_regressor_are_the_per_sample_ones(arm):
    robot, truth_arm = arm
    loads = truth_arm.loads
    rng = np.random.default_rng(6)
    q = rng.uniform(-3, 3, (30, 6))
    mass, com = rng.uniform(0, 1, 30), rng.uniform(-0.1, 0.1, (30, 3))
    many = BatchLoadModel(loads).theoretical_loads(q, mass, com)
    bodies = identified_bodies(loads)
    regressor = GravityRegressor.build(loads, Samples(np.arange(30.0), mass, com, q,
                                                      np.zeros((30, 8))), bodies)
    model = loads.model
    carries = np.array([[sj in model.supports[j] for sj in loads.sensor_joint] for j in bodies],
                       dtype=float)
    data = model.createData()   # loads.data belongs to its probe model
    for k in range(len(q)):
        kin = loads.evaluate(robot.configuration(q[k]))
        pin.forwardKinematics(model, data, robot.configuration(q[k]))
        np.testing.assert_allclose(many[k], loads.theoretical_loads(
            robot.configuration(q[k]), mass[k], com[k]), rtol=1e-12, atol=1e-12)
        one = [kin.sensor_rotation[None], kin.sensor_position[None]]
        for b, j in enumerate(bodies):
            pose = data.oMi[j]
            np.testing.assert_allclose(
                regressor.links[:, k, :, :, 4 * b:4 * b + 4],
                _unit_regressor(*one, pose.rotation[None], pose.translation[None],
                                carries[b])[:, 0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(regressor.weight[:, k], _unit_regressor(
            *one, kin.ee_rotation[None], kin.ee_position[None], np.ones(8))[:, 0],
            rtol=1e-12, atol=1e-12)
