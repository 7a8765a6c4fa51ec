"""The sim's routines without ROS: smooth moves, dwells, load changes, ramped pushes."""
from conftest import ARM_URDF
import numpy as np
import pytest

from torque_calib_ros.core.pose_planning import PlannedPose
from torque_calib_ros.core.robot import Robot
from torque_calib_ros.sim.routine import (calibration_steps, ChangeLoad, Hold, min_jerk,
                                          mount_gravity, Move, planned_steps, RoutinePlayer,
                                          validation_steps)

G = 9.80665


@pytest.fixture(scope='module')
def robot():
    return Robot.from_file(ARM_URDF)


def test_min_jerk_starts_and_ends_at_rest():
    assert min_jerk(0.0) == (0.0, 0.0)
    assert min_jerk(1.0) == (1.0, 0.0)
    assert min_jerk(0.5)[0] == pytest.approx(0.5)
    assert min_jerk(2.0) == (1.0, 0.0)


def test_moves_are_smooth_and_holds_are_still():
    target = np.array([1.0, -1.0])
    player = RoutinePlayer([Move(target, 1.0), Hold(0.5)], start=[0.0, 0.0], t0=10.0)
    assert player.state(10.0).positions == pytest.approx([0, 0])
    mid = player.state(10.5)
    assert mid.positions == pytest.approx([0.5, -0.5])
    assert mid.velocities == pytest.approx([1.875, -1.875])   # 30/16 of the mean speed
    hold = player.state(11.2)
    assert hold.positions == pytest.approx(target) and not hold.velocities.any()
    assert not hold.done and player.state(11.6).done


def test_a_stalled_tick_still_holds_every_pose():
    """A tick late by more than a hold must not skip it: every pose is seen still."""
    a, b = np.array([1.0, 0.0]), np.array([2.0, 0.0])
    steps = [Move(a, 0.1), Hold(0.1), Move(b, 0.1), Hold(0.1)]
    player = RoutinePlayer(steps, start=[0.0, 0.0], t0=0.0)
    stalled = player.state(0.5)             # 0.3 s late: past the first hold and move
    assert stalled.positions == pytest.approx(a) and not stalled.velocities.any()
    assert not stalled.done
    assert player.state(0.56).velocities.any()   # then moves on to the next pose
    assert player.state(0.7).positions == pytest.approx(b) and not player.state(0.7).done


def test_a_load_change_waits_for_confirmation_with_the_weight_already_on():
    load = ChangeLoad(0.5, (0.0, 0.0, 0.05))
    player = RoutinePlayer([Hold(0.1), load, Move(np.ones(2), 1.0)], [0.0, 0.0], t0=0.0)
    assert player.state(0.05).pending_load is None
    waiting = player.state(5.0)
    assert waiting.pending_load is load and waiting.load_mass == 0.5
    assert waiting.positions == pytest.approx([0, 0])   # holds still meanwhile
    player.confirm_load(load, 5.0)
    assert player.state(5.5).positions == pytest.approx([0.5, 0.5])
    player.confirm_load(load, 6.0)                         # a late answer changes nothing
    assert player.state(6.0).done


def test_calibration_visits_new_poses_for_each_load(robot):
    steps = calibration_steps(robot, np.random.default_rng(0), 5, 0.5,
                              [(0, 0, 0.05), (0.08, 0, 0.03)], 0.4, 0.5)
    loads = [s for s in steps if isinstance(s, ChangeLoad)]
    assert [(c.mass, c.com) for c in loads] == [(0.0, (0.0, 0.0, 0.0)),
                                                (0.5, (0.0, 0.0, 0.05)),
                                                (0.5, (0.08, 0.0, 0.03))]
    assert sum(isinstance(s, Move) for s in steps) == 15
    targets = np.array([s.target for s in steps if isinstance(s, Move)])
    assert np.ptp(targets, axis=0).min() > 2.0     # every joint over a wide range


def test_a_planned_session_visits_its_poses_and_moves_the_weight_only_when_told():
    bar = (0.1, 0.0, 0.03)
    poses = [PlannedPose(np.full(2, k), m, c) for k, (m, c) in enumerate(
        [(0.0, (0.0, 0.0, 0.0))] * 2 + [(0.5, bar)] * 3)]
    steps = planned_steps(poses, 0.4, 0.5)
    assert [(s.mass, s.com) for s in steps if isinstance(s, ChangeLoad)] == [
        (0.0, (0.0, 0.0, 0.0)), (0.5, bar)]
    assert [s.target[0] for s in steps if isinstance(s, Move)] == [0, 1, 2, 3, 4]
    assert isinstance(steps[5], ChangeLoad)   # after the two unloaded poses and their holds
    assert sum(isinstance(s, Hold) and s.duration == 0.5 for s in steps) == 5


def test_validation_pushes_ramp_to_max_force_along_x_y_z_first(robot):
    steps = validation_steps(robot, np.random.default_rng(0), 4, 5.0, 0.4, 2.0)
    pushes = [s.peak_wrench for s in steps if isinstance(s, Hold)]
    assert np.allclose(pushes[0][:3], [5, 0, 0]) and np.allclose(pushes[2][:3], [0, 0, 5])
    assert all(np.linalg.norm(p[:3]) == pytest.approx(5.0) for p in pushes)
    player = RoutinePlayer(steps, np.zeros(6), t0=0.0)
    assert player.state(0.4 + 1.0).wrench[:3] == pytest.approx([5, 0, 0])   # peak mid-hold
    assert player.state(0.4 + 0.5).wrench[0] == pytest.approx(2.5)


def test_mount_gravity():
    assert mount_gravity(0.0) == pytest.approx((0, 0, -G))
    gx, gy, gz = mount_gravity(20.0)
    assert gx == 0 and gy == pytest.approx(-G * np.sin(np.deg2rad(20))) and gz < 0
