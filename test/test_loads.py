"""Theoretical loads (eqs. 3-6 plus the links' weight) against Pinocchio's Newton-Euler."""
from conftest import ARM_URDF, MIXED_AXES_URDF, TILTED_GRAVITY
import numpy as np
import pinocchio as pin
import pytest

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.layout import parse_layout
from torque_calib_ros.core.model.robot import LoadModel, Robot


def newton_euler_loads(load_model, q, mass, com_ee):
    """-f_j from rnea with the weight as an external force: an independent oracle."""
    model = load_model.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    ee = model.frames[load_model.ee_frame_id]
    joint = ee.parentJoint
    com_joint = ee.placement.act(np.asarray(com_ee, dtype=float))
    force = data.oMi[joint].rotation.T @ (mass * load_model.robot.gravity)
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    fext[joint] = pin.Force(force, np.cross(com_joint, force))
    zero = np.zeros(model.nv)
    pin.rnea(model, data, q, zero, zero, fext)
    return np.stack([-p.actInv(data.f[j]).vector
                     for j, p in zip(load_model.sensor_joint, load_model.sensor_placement)])


@pytest.mark.parametrize('urdf', [ARM_URDF, MIXED_AXES_URDF])
def test_loads_match_newton_euler(urdf, layout):
    robot = Robot.from_file(urdf, gravity=TILTED_GRAVITY)
    loads = LoadModel(robot, layout)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = robot.configuration(rng.uniform(-3, 3, len(robot.joint_names)))
        com = rng.uniform(-0.1, 0.1, 3)
        got = loads.theoretical_loads(q, 0.7, com)
        np.testing.assert_allclose(got, newton_euler_loads(loads, q, 0.7, com), atol=1e-9)


def test_external_wrench_map_is_the_wrench_transport(layout):
    """L_i = X_i F: a force at the ee seen from the sensor adds the moment r x f."""
    robot = Robot.from_file(ARM_URDF)
    loads = LoadModel(robot, layout, link_gravity=False)
    kin = loads.evaluate(robot.configuration([0.1, -0.7, 1.2, 0.3, -0.4, 0.9]))
    f = np.array([1.0, -2.0, 3.0])
    x = kin.wrench_maps()
    for k in range(len(x)):
        r = kin.ee_position - kin.sensor_position[k]
        rt = kin.sensor_rotation[k].T
        np.testing.assert_allclose(x[k] @ np.r_[f, 0, 0, 0], np.r_[rt @ f, rt @ np.cross(r, f)],
                                   atol=1e-12)


def test_joint_sensor_z_is_the_signed_joint_axis(layout):
    robot = Robot.from_file(MIXED_AXES_URDF)
    loads = LoadModel(robot, layout)
    model, data = robot.model, robot.model.createData()
    q = robot.configuration(np.random.default_rng(2).uniform(-2, 2, 6))
    pin.forwardKinematics(model, data, q)
    kin = loads.evaluate(q)
    for k, spec in enumerate(loads.layout.sensors):
        if spec.joint is None:
            continue
        jid = model.getJointId(spec.joint)
        axis_world = data.oMi[jid].rotation @ np.asarray(data.joints[jid].S).reshape(6)[3:]
        np.testing.assert_allclose(kin.sensor_rotation[k][:, 2], axis_world, atol=1e-12)
    elbow = [s for s in loads.layout.sensors if s.joint == 'elbow_joint'][0]
    assert 'Unaligned' in model.joints[model.getJointId('elbow_joint')].shortname()
    assert elbow.rpy[0] == pytest.approx(np.pi / 2)   # z turned onto -y


def test_fingerprint_ignores_formatting_and_sees_a_changed_mass():
    text = ARM_URDF.read_text()
    base = Robot(text).fingerprint
    assert Robot(text.replace('\n', '\n  ') + '<!-- reformatted -->\n').fingerprint == base
    assert Robot(text.replace('mass value="8.393"', 'mass value="8.4"')).fingerprint != base


@pytest.mark.parametrize('entry, message', [
    ({'name': 'x', 'joint': 'no_such_joint'}, "unknown joint 'no_such_joint'"),
    ({'name': 'x', 'link': 'no_such_link'}, "unknown link 'no_such_link'"),
    ({'name': 'x', 'link': 'base_link'}, 'does not move with any joint'),
])
def test_bad_sensor_names_are_named(entry, message):
    robot = Robot.from_file(ARM_URDF)
    layout = parse_layout({'ee_frame': 'tool0', 'sensors': [entry]}, 'test')
    with pytest.raises(InputError, match=message):
        robot.resolve_sensors(layout)


def test_unknown_ee_frame_is_named():
    robot = Robot.from_file(ARM_URDF)
    sensors = [{'name': 'a', 'joint': 'elbow_joint'}]
    layout = parse_layout({'ee_frame': 'gripper', 'sensors': sensors}, 'test')
    with pytest.raises(InputError, match="unknown ee_frame 'gripper'"):
        LoadModel(robot, layout)


def test_link_gravity_is_the_weight_of_everything_distal(layout):
    """Hand-summed m g at each distal centre of mass, moment about the sensor origin."""
    robot = Robot.from_file(MIXED_AXES_URDF, gravity=TILTED_GRAVITY)
    loads = LoadModel(robot, layout)
    model, data = robot.model, robot.model.createData()
    gravity = np.asarray(TILTED_GRAVITY)
    for q_values in np.random.default_rng(8).uniform(-3, 3, (10, 6)):
        q = robot.configuration(q_values)
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        kin = loads.evaluate(q)
        for k, spec in enumerate(loads.layout.sensors):
            # The sensor pose from the link frame and the layout's xyz/rpy, not LoadModel's.
            link = data.oMf[model.getFrameId(spec.link, pin.FrameType.BODY)]
            pose = link * pin.SE3(pin.rpy.rpyToMatrix(*spec.rpy), np.asarray(spec.xyz))
            np.testing.assert_allclose(kin.sensor_position[k], pose.translation, atol=1e-12)
            np.testing.assert_allclose(kin.sensor_rotation[k], pose.rotation, atol=1e-12)
            joint = model.frames[model.getFrameId(spec.link, pin.FrameType.BODY)].parentJoint
            force, moment = np.zeros(3), np.zeros(3)
            for body in model.subtrees[joint]:
                inertia = model.inertias[body]
                weight = inertia.mass * gravity
                com = data.oMi[body].act(inertia.lever)
                force += weight
                moment += np.cross(com - pose.translation, weight)
            expected = np.r_[pose.rotation.T @ force, pose.rotation.T @ moment]
            np.testing.assert_allclose(kin.link_load[k], expected, atol=1e-9)


def test_fingerprint_ignores_last_bit_differences():
    text = ARM_URDF.read_text()
    assert 'rpy="0 1.570796327 0"' in text
    nudged = text.replace('rpy="0 1.570796327 0"', 'rpy="0 1.570796327000003 0"')
    assert nudged != text and Robot(nudged).fingerprint == Robot(text).fingerprint
