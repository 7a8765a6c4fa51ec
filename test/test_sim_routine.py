"""The sim's routines without ROS: smooth moves, dwells, load changes, ramped pushes."""
from conftest import ARM_URDF
import numpy as np
import pytest

from torque_calib_ros.core.calibration.pose_planning import PlannedPose
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.sim.routine import (calibration_steps, ChangeLoad, Hold, min_jerk,
                                          mount_gravity, Move, planned_steps, RoutinePlayer, Sway,
                                          validation_steps)

G = 9.80665


@pytest.fixture(scope='module')
def robot():
    return Robot.from_file(ARM_URDF)


def test_min_jerk_starts_and_ends_at_rest():
    assert min_jerk(0.0) == (0.0, 0.0, 0.0)
    assert min_jerk(1.0) == (1.0, 0.0, 0.0)
    assert min_jerk(0.5)[0] == pytest.approx(0.5)
    assert min_jerk(2.0) == (1.0, 0.0, 0.0)


def play(steps, t):
    """Play steps at 500 Hz from 0 as the sim node does; -> the state at time t."""
    player = RoutinePlayer(steps, np.zeros(6), t0=0.0)
    for tick in np.arange(0.0, t, 0.002):
        player.state(tick)
    return player.state(t)


def starts(steps):
    """Start time of each step, played from 0."""
    return np.concatenate([[0.0], np.cumsum([s.duration for s in steps])])


def test_velocities_and_accelerations_are_the_derivatives_of_the_positions(robot):
    """Central differences of the played positions: the truth model gets q, q-dot, q-ddot."""
    steps = validation_steps(robot, np.random.default_rng(1), 1, 5.0, 0.4, 2.0, 1, [1.0])
    t0 = starts(steps)
    dt = 1e-4
    for t in (0.2 * t0[1], 0.7 * t0[1], t0[6] + 0.5, t0[6] + 2.9, t0[10] + 1.3):
        q = [play(steps, t + d).positions for d in (-dt, 0.0, dt)]
        state = play(steps, t)
        assert state.velocities == pytest.approx((q[2] - q[0]) / (2 * dt), rel=1e-5,
                                                 abs=1e-6)
        assert state.accelerations == pytest.approx((q[2] - 2 * q[1] + q[0]) / dt**2,
                                                    rel=1e-4, abs=1e-3)


def test_moving_pushes_sway_every_joint_at_the_peak_speed_from_rest_to_rest(robot):
    steps = validation_steps(robot, np.random.default_rng(0), 2, 5.0, 0.4, 2.0, 2, [0.5, 1.0])
    sways = [s for s in steps if isinstance(s, Sway) and s.phase != 'settle']
    assert [s.phase for s in sways] == ['moving 0.5'] * 3 + ['moving 1'] * 3
    assert not sways[0].peak_wrench.any() and not sways[3].peak_wrench.any()   # no contact
    assert all(np.linalg.norm(s.peak_wrench[:3]) == pytest.approx(5.0)
               for s in sways if s.peak_wrench.any())
    t0 = starts(steps)
    start = t0[8]              # two still pushes, then the move and settle before the sway
    period = 1.0 / 0.3
    player = RoutinePlayer(steps, np.zeros(6), t0=0.0)
    assert [player.state(t).phase for t in (0.5 * t0[1], t0[1] + 0.1, t0[2] + 0.1)] == [
        'move', 'settle', 'still']
    for t in np.arange(1.0, start, 0.002):
        player.state(t)
    before = player.state(start - 1e-6)
    sway = [player.state(start + f * period) for f in np.linspace(0.0, 0.999, 1000)]
    assert sway[0].phase == 'settle' and sway[-1].phase == 'moving 0.5'
    assert np.abs([s.velocities for s in sway]).max(axis=0) == pytest.approx([0.5] * 6,
                                                                             rel=1e-3)
    assert sway[0].velocities == pytest.approx(np.zeros(6))
    end = player.state(start + period - 1e-6)
    assert end.positions == pytest.approx(before.positions, abs=1e-5)
    assert end.velocities == pytest.approx(np.zeros(6), abs=1e-5)
    limits = robot.model.upperPositionLimit
    assert all(np.all(np.abs(s.positions) <= limits) for s in sway)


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
    pushes = [s.peak_wrench for s in steps if isinstance(s, Hold) and s.phase == 'still']
    assert np.allclose(pushes[0][:3], [5, 0, 0]) and np.allclose(pushes[2][:3], [0, 0, 5])
    assert all(np.linalg.norm(p[:3]) == pytest.approx(5.0) for p in pushes)
    player = RoutinePlayer(steps, np.zeros(6), t0=0.0)
    t0 = starts(steps)
    assert not player.state(t0[1] + 0.1).wrench.any()        # settling after the move
    assert player.state(t0[2] + 1.0).wrench[:3] == pytest.approx([5, 0, 0])   # peak mid-hold
    assert player.state(t0[2] + 0.5).wrench[0] == pytest.approx(2.5)


def test_validation_moves_keep_within_the_joint_velocity_limits(robot):
    steps = validation_steps(robot, np.random.default_rng(0), 4, 5.0, 0.4, 2.0, 1, [1.0],
                             start=np.full(6, 0.5))
    at = np.full(6, 0.5)
    for move in (s for s in steps if isinstance(s, Move)):
        speed = 1.875 * np.abs(move.target - at).max() / move.duration
        assert speed <= robot.model.velocityLimit.max() + 1e-9 and move.duration >= 0.4
        at = move.target
    assert max(s.duration for s in steps if isinstance(s, Move)) > 1.0   # slowed down


def test_mount_gravity():
    assert mount_gravity(0.0) == pytest.approx((0, 0, -G))
    gx, gy, gz = mount_gravity(20.0)
    assert gx == 0 and gy == pytest.approx(-G * np.sin(np.deg2rad(20))) and gz < 0
