"""The pose planner: better than random poses, within the limits, and the traps said first."""
from conftest import ARM_URDF, MIXED_AXES_URDF, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.calibration.pose_planning import (design_frame_std, joint_ranges,
                                                             load_cases, plan_poses, random_poses)
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.samples import Samples
from torque_calib_ros.core.model.layout import load_layout, parse_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.sensor_model.compliance import fit_compliance
from torque_calib_ros.sim import truth

pytestmark = pytest.mark.slow

BAR = ((0.1, 0.0, 0.03), (0.0, 0.1, 0.03))
UPRIGHT = (0.0, 0.0, -9.80665)
# A layout with joint sensors only on the arm with mixed-sign axes.
JOINTS_ONLY = parse_layout({'ee_frame': 'tool0', 'sensors': [
    {'name': f'j{k + 1}', 'joint': j} for k, j in enumerate(
        ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
         'wrist_2_joint', 'wrist_3_joint'))]}, 'joints only')


def random_design_std(robot, layout, count, seed):
    """Return the expected errors of `count` random poses, the loads taken in turn."""
    positions = random_poses(robot, count, np.random.default_rng(seed))
    cases = load_cases(0.5, BAR)
    return design_frame_std(robot, layout, positions, [cases[k % 3][0] for k in range(count)],
                            [cases[k % 3][1] for k in range(count)])


def plan_and_ratios(urdf, layout):
    robot = Robot.from_file(urdf, gravity=TILTED_GRAVITY)
    plan = plan_poses(robot, layout, 40, 0.5, BAR)
    planned = np.array([o.frame_std for o in plan.outlook])
    ratios = {n: planned / random_design_std(robot, layout, n, seed=3) for n in (40, 400)}
    return robot, plan, ratios


@pytest.fixture(scope='module', params=['bundled', 'mixed_axes_joints_only'])
def planned(request):
    if request.param == 'bundled':
        return plan_and_ratios(ARM_URDF, load_layout(SENSORS))
    return plan_and_ratios(MIXED_AXES_URDF, JOINTS_ONLY)


def test_planned_poses_beat_as_many_random_poses(planned):
    robot, plan, ratios = planned
    assert all(o.identifiable for o in plan.outlook)
    ratio = ratios[40]
    # Measured: median 0.81 / 0.84, worst 1.04 / 0.95 (every sensor, gamma, tilts, offsets).
    assert np.median(ratio) < 0.9
    assert ratio.max() < 1.15


def test_forty_planned_poses_against_four_hundred_random_ones(planned):
    """
    Record the issue's comparison: 400 random poses have ten times the samples.

    Even a design for one sensor alone reaches only about 0.65 of 40 random poses' errors
    (about twice their information), so 40 planned poses cannot match 400 random ones
    (sqrt(10) = 3.2 times smaller errors); measured median 2.71 / 2.75, worst 3.31 / 3.20.
    """
    ratio = planned[2][400]
    assert 2.0 < np.median(ratio) < 3.2
    assert ratio.max() < 3.8


def test_planned_poses_are_within_the_joint_limits_and_grouped_by_load(planned):
    robot, plan, _ = planned
    lower, upper = joint_ranges(robot)
    q = np.array([p.positions for p in plan.poses])
    assert len(q) == 40 and np.all(q >= lower) and np.all(q <= upper)
    loads = [(p.load_kg, p.load_com) for p in plan.poses]
    changes = sum(a != b for a, b in zip(loads, loads[1:]))
    assert changes == plan.load_moves == 2   # unloaded, then each bar end once
    assert loads[0] == (0.0, (0.0, 0.0, 0.0)) and loads.count(loads[0]) >= 7


def test_expected_errors_match_monte_carlo_and_the_fit_identifies_every_sensor():
    """
    Simulate the truth arm at the planned poses many times: the spread is the predicted one.

    The regression is linear, so this holds whatever the true frame; at the nominal frame
    gamma, the tilts and the offsets are Ctz, Cty, -Ctx, Cfy and -Cfx over gamma.
    """
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    layout = robot.resolve_sensors(load_layout(SENSORS))
    noise = 0.01
    plan = plan_poses(robot, layout, 40, 0.5, BAR, noise_torque=noise)
    arm = truth.TruthArm(robot, layout, truth.table1_sensors(noise_torque=noise))
    rng = np.random.default_rng(7)
    positions = np.array([p.positions for p in plan.poses])
    loads = np.array([arm.loads.theoretical_loads(robot.configuration(p.positions), p.load_kg,
                                                  p.load_com) for p in plan.poses])
    clean = np.einsum('mij,ij->mi', loads, arm.compliance) + arm.bias
    gamma = np.linalg.norm(arm.compliance[:, 3:], axis=1)
    estimates = []
    for _ in range(60):
        z = clean + rng.normal(0.0, arm.noise, size=clean.shape)
        estimates.append([fit_compliance(loads[:, k], z[:, k]).compliance[[5, 4, 3, 1, 0]]
                          / gamma[k] for k in range(len(gamma))])
    spread = np.std(np.array(estimates), axis=0)            # (sensors, 5)
    predicted = np.array([o.frame_std for o in plan.outlook])
    assert spread / predicted == pytest.approx(np.ones_like(spread), abs=0.35)
    samples = Samples(np.arange(40.0), np.array([p.load_kg for p in plan.poses]),
                      np.array([p.load_com for p in plan.poses]), positions, clean)
    cal = fit_calibration(robot, layout, samples, model='compliance')
    assert all(s.identifiable for s in cal.sensors), [s.reason for s in cal.sensors]


def test_upright_robot_and_one_load_point_are_flagged_before_any_data():
    robot = Robot.from_file(ARM_URDF, gravity=UPRIGHT)
    plan = plan_poses(robot, load_layout(SENSORS), 40, 0.5, [(0.0, 0.0, 0.0)])
    outlook = {o.name: o for o in plan.outlook}
    assert not outlook['s1'].identifiable
    assert 'never sees torque about its own axis' in outlook['s1'].reason
    assert 'tilt the mount' in outlook['s1'].reason
    assert not outlook['s6'].identifiable
    assert 'two or more points' in outlook['s6'].reason
    assert outlook['s2'].identifiable and 'axial sensitivity will be assumed zero' in \
        outlook['s2'].note
    # The same robot tilted, with the weight at both ends of a bar: every sensor determined.
    tilted = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    assert all(o.identifiable for o in plan_poses(tilted, load_layout(SENSORS), 40, 0.5,
                                                  BAR).outlook)


def test_keep_out_limits_are_respected():
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    plan = plan_poses(robot, load_layout(SENSORS), 30, 0.5, BAR,
                      limits={'shoulder_pan_joint': (-0.5, 0.5), 'elbow_joint': (0.2, 2.0)},
                      candidates=400)
    q = np.array([p.positions for p in plan.poses])
    assert np.all(np.abs(q[:, 0]) <= 0.5)
    assert np.all((q[:, 2] >= 0.2) & (q[:, 2] <= 2.0))


@pytest.mark.parametrize('kwargs, message', [
    ({'limits': {'no_such_joint': (0.0, 1.0)}}, "unknown joint 'no_such_joint'"),
    ({'limits': {'elbow_joint': (1.0, 0.0)}}, 'need lo < hi'),
    ({'limits': {'elbow_joint': (-4.0, 0.0)}}, 'reaches outside its URDF limits'),
    ({'count': 5}, '-n must be at least 12'),
    ({'count': 51}, '-n must be at most 50'),
    ({'load_kg': 0.0}, '--load-kg must be > 0'),
    ({'noise_torque': float('nan')}, '--noise must be > 0'),
])
def test_bad_planner_input_is_one_clear_error(kwargs, message):
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    args = {'count': 20, 'load_kg': 0.5, 'load_coms': BAR, 'candidates': 50}
    args.update(kwargs)
    with pytest.raises(InputError, match=message):
        plan_poses(robot, load_layout(SENSORS), **args)


def test_every_load_group_starts_with_a_move(planned):
    """After a load change the calibrate node samples only once the arm has moved."""
    plan = planned[1]
    for a, b in zip(plan.poses, plan.poses[1:]):
        assert np.abs(a.positions - b.positions).max() > 0.05
