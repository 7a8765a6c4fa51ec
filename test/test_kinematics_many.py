"""
The batch RNEA (core.model.kinematics_many, the fast form) against Pinocchio (the reference).

On random arms (random joint types, axes, placements, inertias, a side branch) and on the
bundled ones, panda7 with its fingers locked included: JointChain.rnea against
pinocchio.rnea and its forward kinematics, BatchLoadModel.evaluate against the per-sample
LoadModel.evaluate, both to 1e-10.
"""
from conftest import ARM_URDF, MIXED_AXES_URDF, ROOT, TILTED_GRAVITY
import numpy as np
import pinocchio as pin
import pytest

from torque_calib_ros.core.model.kinematics_many import BatchLoadModel, JointChain
from torque_calib_ros.core.model.layout import load_layout, SensorLayout, SensorSpec
from torque_calib_ros.core.model.robot import LoadModel, Robot

PANDA_URDF = ROOT / 'test' / 'data' / 'panda7.urdf'
PANDA_SENSORS = ROOT / 'test' / 'data' / 'panda7_sensors.yaml'
TOLERANCE = 1e-10
FIELDS = ('sensor_rotation', 'sensor_position', 'ee_rotation', 'ee_position', 'link_world',
          'ee_angular_velocity', 'ee_angular_acceleration', 'ee_acceleration')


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


@pytest.mark.parametrize('name', sorted(ARMS))
def test_batch_rnea_is_pinocchios(name):
    robot, _ = ARMS[name]()
    model = robot.model
    data = model.createData()
    chain = JointChain(model)
    q, v, a = motion(robot, np.random.default_rng(4), 20)
    for moving in (False, True):
        world, vel, acc, force = chain.rnea(q, v if moving else None, a if moving else None)
        for k in range(len(q)):
            config = robot.configuration(q[k])
            qd = v[k] if moving else np.zeros(model.nv)
            qdd = a[k] if moving else np.zeros(model.nv)
            tau = pin.rnea(model, data, config, qd, qdd)
            pin.forwardKinematics(model, data, config, qd, qdd)
            for j in range(1, model.njoints):
                close(world[j][0][k], data.oMi[j].rotation, f'oMi[{j}] rotation')
                close(world[j][1][k], data.oMi[j].translation, f'oMi[{j}] translation')
                if moving:
                    close(vel[j][0][k], data.v[j].linear, f'v[{j}]')
                    close(vel[j][1][k], data.v[j].angular, f'w[{j}]')
                close(acc[j][0][k], data.a_gf[j].linear, f'a_gf[{j}] linear')
                close(acc[j][1][k], data.a_gf[j].angular, f'a_gf[{j}] angular')
                close(force[j][0][k], data.f[j].linear, f'f[{j}] linear')
                close(force[j][1][k], data.f[j].angular, f'f[{j}] angular')
                # The joint torque is S^T f: what the reference returns.
                s = np.concatenate([chain.linear[j], chain.angular[j]])
                close(s @ np.concatenate([force[j][0][k], force[j][1][k]]),
                      tau[model.joints[j].idx_v], f'tau[{j}]')


@pytest.mark.parametrize('name', sorted(ARMS))
@pytest.mark.parametrize('link_gravity', [True, False])
def test_batch_load_model_is_the_per_sample_one(name, link_gravity):
    robot, layout = ARMS[name]()
    loads = LoadModel(robot, layout, link_gravity)
    batch = BatchLoadModel(loads)
    q, v, a = motion(robot, np.random.default_rng(5), 20)
    for moving in (False, True):
        many = batch.evaluate(q, v if moving else None, a if moving else None)
        for k in range(len(q)):
            one = loads.evaluate(robot.configuration(q[k]), v[k] if moving else None,
                                 a[k] if moving else None)
            for field in FIELDS:
                close(getattr(many, field)[k], getattr(one, field), field)
