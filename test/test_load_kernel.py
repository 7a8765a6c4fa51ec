"""
The compiled kinematics and loads (core.model.load_kernel) against Pinocchio's own functions.

On random arms (random joint types, axes, placements, inertias, a side branch) and on the
bundled ones, the mixed-axes arm and panda7 with its fingers locked included: the kernel's
rnea against pinocchio.rnea and its forward kinematics, BatchLoadModel.evaluate (the loop
form) against LoadModel.evaluate (Pinocchio's RNEA and frame placements), both to 1e-10;
the step's loads_one is the loop form's sample exactly.
"""
from conftest import ARM_URDF, MIXED_AXES_URDF, ROOT, TILTED_GRAVITY
import numpy as np
import pinocchio as pin
import pytest

from torque_calib_ros.core.model.joint_chain import JointChain
from torque_calib_ros.core.model.kinematics_many import BatchLoadModel
from torque_calib_ros.core.model.layout import load_layout, SensorLayout, SensorSpec
from torque_calib_ros.core.model.load_kernel import loads_one, rnea, unpack
from torque_calib_ros.core.model.robot import LoadModel, Robot

PANDA_URDF = ROOT / 'test' / 'data' / 'panda7.urdf'
PANDA_SENSORS = ROOT / 'test' / 'data' / 'panda7_sensors.yaml'
TOLERANCE = 1e-10
FIELDS = ('sensor_rotation', 'sensor_position', 'ee_rotation', 'ee_position', 'link_world')


def _numbers(values):
    return ' '.join(f'{v:.17g}' for v in values)


def _link(name, rng):
    """Return a link with a random mass, CoM and positive definite inertia."""
    root = rng.normal(size=(3, 3)) * 0.05
    inertia = root @ root.T + np.eye(3) * 1e-3
    return (f'<link name="{name}"><inertial><origin xyz="{_numbers(rng.uniform(-0.1, 0.1, 3))}"'
            f' rpy="{_numbers(rng.uniform(-1, 1, 3))}"/><mass value="{rng.uniform(0.2, 3):.17g}"/>'
            f'<inertia ixx="{inertia[0, 0]:.17g}" ixy="{inertia[0, 1]:.17g}" '
            f'ixz="{inertia[0, 2]:.17g}" iyy="{inertia[1, 1]:.17g}" iyz="{inertia[1, 2]:.17g}" '
            f'izz="{inertia[2, 2]:.17g}"/></inertial></link>')


def _joint(name, kind, parent, child, rng):
    axis = rng.normal(size=3)
    limit = ('' if kind in ('continuous', 'fixed') else
             '<limit lower="-0.5" upper="0.5" effort="10" velocity="1"/>' if kind == 'prismatic'
             else '<limit lower="-3.2" upper="3.2" effort="10" velocity="1"/>')
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{_numbers(rng.uniform(-0.3, 0.3, 3))}" '
            f'rpy="{_numbers(rng.uniform(-np.pi, np.pi, 3))}"/>'
            f'<axis xyz="{_numbers(axis / np.linalg.norm(axis))}"/>{limit}</joint>')


def random_arm(seed):
    """Return a random arm (5 to 7 joints of any 1-dof type, a side branch) and a layout."""
    rng = np.random.default_rng(seed)
    count = int(rng.integers(5, 8))
    kinds = rng.choice(['revolute', 'revolute', 'continuous', 'prismatic'], count)
    parts = ['<robot name="random"><link name="base"/>']
    for k in range(count):
        parts += [_link(f'link{k}', rng),
                  _joint(f'joint{k}', kinds[k], f'link{k - 1}' if k else 'base', f'link{k}', rng)]
    # A side branch: its joint moves, and its load is not on the way to the ee.
    parts += [_link('side', rng), _joint('side_joint', 'revolute', 'link1', 'side', rng),
              '<link name="tool0"/>', _joint('tool_joint', 'fixed', f'link{count - 1}', 'tool0',
                                             rng), '</robot>']
    robot = Robot(''.join(parts), gravity=TILTED_GRAVITY)
    sensors = tuple(SensorSpec(name=f's{k}', link=f'link{k}',
                               xyz=tuple(rng.uniform(-0.2, 0.2, 3)),
                               rpy=tuple(rng.uniform(-np.pi, np.pi, 3))) for k in range(count))
    return robot, SensorLayout(ee_frame='tool0', sensors=sensors)


def panda_locked():
    layout = load_layout(PANDA_SENSORS)
    return (Robot.from_file(PANDA_URDF, gravity=TILTED_GRAVITY,
                            locked_joints=dict(layout.locked_joints)), layout)


def bundled(urdf):
    return Robot.from_file(urdf, gravity=TILTED_GRAVITY), load_layout(ROOT / 'config' /
                                                                      'sensors.yaml')


ARMS = {'arm6': lambda: bundled(ARM_URDF), 'mixed_axes': lambda: bundled(MIXED_AXES_URDF),
        'panda7_locked': panda_locked,
        **{f'random{seed}': (lambda seed=seed: random_arm(seed)) for seed in range(6)}}


def motion(robot, rng, count):
    lower, upper = robot.position_limits()
    q = rng.uniform(np.maximum(lower, -np.pi), np.minimum(upper, np.pi),
                    (count, len(robot.joint_names)))
    return q, rng.uniform(-2, 2, q.shape), rng.uniform(-5, 5, q.shape)


def close(many, one, what):
    np.testing.assert_allclose(many, one, rtol=TOLERANCE, atol=TOLERANCE, err_msg=what)


def ee_motion(kin):
    """Pinocchio's ee motion as the kernel's rows."""
    return np.stack([kin.ee_angular_velocity, kin.ee_angular_acceleration, kin.ee_acceleration])


@pytest.mark.parametrize('name', sorted(ARMS))
def test_rnea_is_pinocchios(name):
    robot, layout = ARMS[name]()
    model = robot.model
    data = model.createData()
    tree = unpack(*(lambda c: (c.floats, c.ints))(JointChain(LoadModel(robot, layout))))[0]
    q, v, a = motion(robot, np.random.default_rng(4), 20)
    joints = model.njoints
    for moving in (False, True):
        for k in range(len(q)):
            rot, pos = np.empty((joints, 3, 3)), np.empty((joints, 3))
            vel, acc, force = (np.empty((joints, 6)) for _ in range(3))
            rnea(tree, q[k], v[k], a[k], moving, rot, pos, vel, acc, force,
                 np.empty((joints, 3, 3)), np.empty((joints, 3)))
            config = robot.configuration(q[k])
            qd = v[k] if moving else np.zeros(model.nv)
            qdd = a[k] if moving else np.zeros(model.nv)
            tau = pin.rnea(model, data, config, qd, qdd)
            pin.forwardKinematics(model, data, config, qd, qdd)
            for j in range(1, joints):
                close(rot[j], data.oMi[j].rotation, f'oMi[{j}] rotation')
                close(pos[j], data.oMi[j].translation, f'oMi[{j}] translation')
                close(vel[j], data.v[j].vector, f'v[{j}]')
                close(acc[j], data.a_gf[j].vector, f'a_gf[{j}]')
                close(force[j], data.f[j].vector, f'f[{j}]')
                # The joint torque is S^T f: what the reference returns.
                close(np.asarray(data.joints[j].S).reshape(6) @ force[j],
                      tau[model.joints[j].idx_v], f'tau[{j}]')


@pytest.mark.parametrize('name', sorted(ARMS))
@pytest.mark.parametrize('link_gravity', [True, False])
def test_loads_are_pinocchios(name, link_gravity):
    robot, layout = ARMS[name]()
    loads = LoadModel(robot, layout, link_gravity)
    batch = BatchLoadModel(loads)
    chain = batch.chain
    q, v, a = motion(robot, np.random.default_rng(5), 20)
    for moving in (False, True):
        many = batch.evaluate(q, v if moving else None, a if moving else None)
        for k in range(len(q)):
            one = loads.evaluate(robot.configuration(q[k]), v[k] if moving else None,
                                 a[k] if moving else None)
            for field in FIELDS:
                close(getattr(many, field)[k], getattr(one, field), field)
            close(many.ee_motion[k], ee_motion(one), 'ee motion')
            still = loads.evaluate(robot.configuration(q[k]))
            close(many.link_inertial[k], one.link_world - still.link_world, 'link_inertial')
            # The step's kernel is the loop's sample, to the bit.
            step = loads_one(chain.floats, chain.ints, chain.link_gravity, q[k], v[k], a[k],
                             moving)
            for mine, loop in zip(step, (many.sensor_rotation, many.sensor_position,
                                         many.ee_rotation, many.ee_position, many.link_world,
                                         many.link_inertial, many.ee_motion,
                                         many.joint_rotation, many.joint_position)):
                np.testing.assert_array_equal(mine, loop[k])
