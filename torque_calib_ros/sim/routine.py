"""
What the simulated arm does over time: poses, moves, loads and applied wrenches.

A routine is a list of steps played against a clock. Moves follow a minimum-jerk profile
(zero velocity and acceleration at both ends), so a calibrate node sees clean still
periods; sways are joint sinusoids from rest to rest, for pushes on a moving arm. Every
state carries the commanded velocities and accelerations, from which the truth model
computes the links' inertial loads. A load change waits until the node driving the
routine confirms that the operator side (the calibrate node's parameters) has been told.
No ROS here.
"""
from dataclasses import dataclass, field
import math
from typing import Tuple

import numpy as np

from torque_calib_ros.core.model.robot import STANDARD_GRAVITY
from torque_calib_ros.sim.truth import random_positions

ROUTINES = ('calibration', 'validation', 'idle')
# What the arm is doing, for telling still and moving samples apart in an evaluation.
STILL, MOVE, SETTLE, MOVING = 'still', 'move', 'settle', 'moving'
SWAY_FREQUENCY = 0.3   # Hz
SWAY_PERIODS = 1
# The sim's moves are fast (a random pose in move_time, up to ~13 rad/s and 150 rad/s^2),
# and a sway starts with a step in acceleration: a filtered acceleration lags either for
# tens of ms. The validation lets this long pass before each push (and before the moving
# phase of a sway begins), so its pushes measure the estimator, not that start-up.
SETTLE_TIME = 0.3   # s
# Peak over mean speed of the minimum-jerk profile (30/16).
MIN_JERK_PEAK = 1.875
# Validation pushes along the tool's x, y and z axes first (as in the paper's Fig. 9), then
# in random directions.
AXIS_PUSHES = np.eye(3)


@dataclass(frozen=True)
class Move:
    target: np.ndarray
    duration: float


@dataclass(frozen=True)
class Hold:
    duration: float
    # ramped 0 -> peak -> 0 over the hold
    peak_wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))
    phase: str = STILL


@dataclass(frozen=True)
class Sway:
    """
    q = q0 + A (1 - cos w t) about the pose reached, t from `start` to `start + duration`.

    From t = 0 it starts at rest, though with a step in acceleration (A w^2), and after
    whole periods it is back at q0 at rest. The peak joint speed is |A| w.
    """

    amplitude: np.ndarray   # per joint [rad]
    frequency: float        # Hz
    duration: float         # s
    peak_wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))
    start: float = 0.0      # s into the sinusoid
    phase: str = MOVING


@dataclass(frozen=True)
class ChangeLoad:
    mass: float
    com: Tuple[float, float, float]


@dataclass
class State:
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    wrench: np.ndarray            # external wrench ON the tool, ee axes, about the ee origin
    load_mass: float
    load_com: np.ndarray
    pending_load: ChangeLoad = None   # a load change waiting for confirmation
    done: bool = False
    phase: str = STILL                # STILL, MOVE, or 'moving <peak joint speed>'


def min_jerk(s):
    """Position, velocity and acceleration factors of the minimum-jerk profile, s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return (s**3 * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) ** 2,
            60.0 * s * (1.0 - s) * (1.0 - 2.0 * s))


def triangle(s):
    """0 -> 1 -> 0 over s in [0, 1]: the force is raised gradually, then released."""
    s = min(max(s, 0.0), 1.0)
    return 1.0 - abs(2.0 * s - 1.0)


class RoutinePlayer:
    """Plays steps from a start pose; `state(t)` is the arm and its loads at time t."""

    def __init__(self, steps, start, t0, load_mass=0.0, load_com=(0.0, 0.0, 0.0)):
        self.steps = list(steps)
        self.index = 0
        self.step_start = t0
        self.from_positions = np.asarray(start, dtype=float)
        self.load_mass = float(load_mass)
        self.load_com = np.asarray(load_com, dtype=float)
        self._zero = np.zeros_like(self.from_positions)

    def _advance(self, t):
        step = self.steps[self.index]
        if isinstance(step, Move):
            self.from_positions = np.asarray(step.target, dtype=float)
        self.index += 1
        self.step_start = t

    def state(self, t):
        while self.index < len(self.steps):
            step = self.steps[self.index]
            if isinstance(step, ChangeLoad):
                # The weight hangs on the arm from now on; the routine goes on once the
                # operator side has confirmed it.
                self.load_mass, self.load_com = step.mass, np.asarray(step.com, dtype=float)
                return self._state(self.from_positions, np.zeros(6), pending=step)
            elapsed = t - self.step_start
            if elapsed < step.duration:
                s = elapsed / step.duration
                if isinstance(step, Move):
                    return self._move(step, s)
                wrench = triangle(s) * np.asarray(step.peak_wrench)
                if isinstance(step, Sway):
                    return self._sway(step, elapsed, wrench)
                return self._state(self.from_positions, wrench, phase=step.phase)
            # Carry the overshoot so a late tick does not stretch the routine, but never so
            # much that a stalled process skips the next step: each pose is still held.
            self._advance(max(self.step_start + step.duration, t - self._next_half()))
        return self._state(self.from_positions, np.zeros(6), done=True)

    def _move(self, step, s):
        p, v, a = min_jerk(s)
        delta = np.asarray(step.target) - self.from_positions
        return self._state(self.from_positions + p * delta, np.zeros(6),
                           v * delta / step.duration, a * delta / step.duration**2, MOVE)

    def _sway(self, step, elapsed, wrench):
        w = 2.0 * math.pi * step.frequency
        t = step.start + elapsed
        c, s = math.cos(w * t), math.sin(w * t)
        amplitude = np.asarray(step.amplitude)
        return self._state(self.from_positions + amplitude * (1.0 - c), wrench,
                           amplitude * w * s, amplitude * w * w * c, step.phase)

    def _next_half(self):
        """Half the duration of the step after the current one (0 if there is none)."""
        k = self.index + 1
        if k < len(self.steps) and not isinstance(self.steps[k], ChangeLoad):
            return 0.5 * self.steps[k].duration
        return 0.0

    def pending_load(self):
        step = self.steps[self.index] if self.index < len(self.steps) else None
        return step if isinstance(step, ChangeLoad) else None

    def confirm_load(self, load, t):
        """Go on from time t: the operator side knows about `load` (if still pending)."""
        if self.pending_load() is load:
            self._advance(t)

    def _state(self, q, wrench, qd=None, qdd=None, phase=STILL, pending=None, done=False):
        return State(q, self._zero if qd is None else qd, self._zero if qdd is None else qdd,
                     wrench, self.load_mass, self.load_com, pending, done, phase)


def calibration_steps(robot, rng, poses_per_load, load_mass, load_coms, move_time,
                      dwell_time):
    """Unloaded, then the weight at each centre of mass: every phase visits new poses."""
    steps = []
    loads = [(0.0, (0.0, 0.0, 0.0))] + [(load_mass, tuple(c)) for c in load_coms]
    for mass, com in loads:
        steps.append(ChangeLoad(mass, tuple(float(c) for c in com)))
        for q in random_positions(robot, poses_per_load, rng):
            steps += [Move(q, move_time), Hold(dwell_time)]
    return steps


def planned_steps(poses, move_time, dwell_time):
    """Play a planned session (a poses file): its poses in order, the weight moved when told."""
    steps, load = [], None
    for pose in poses:
        if (pose.load_kg, pose.load_com) != load:
            load = (pose.load_kg, pose.load_com)
            steps.append(ChangeLoad(float(pose.load_kg), tuple(float(c) for c in pose.load_com)))
        steps += [Move(np.asarray(pose.positions, dtype=float), move_time), Hold(dwell_time)]
    return steps


def push_direction(k, rng):
    if k < len(AXIS_PUSHES):
        return AXIS_PUSHES[k]
    direction = rng.normal(size=3)
    return direction / np.linalg.norm(direction)


def validation_steps(robot, rng, poses, max_force, move_time, ramp_time, moving_poses=0,
                     speeds=(), frequency=SWAY_FREQUENCY, start=None):
    """
    Known pushes on the tool at random poses: each raised to max_force, then released.

    First `poses` pushes on the still arm; then, for each peak joint speed in `speeds`, one
    sway with no contact and `moving_poses` sways with a push. The moves from `start` (zero
    when None) to each pose keep within the URDF's joint velocity limits (and last at least
    move_time), each followed by SETTLE_TIME still: a faster move would load the gauges with
    inertial loads no arm sees, and the fault monitor's live noise with them. Played without
    the calibration weight (see RoutinePlayer's load arguments).
    """
    steps = []
    settle = Hold(SETTLE_TIME, phase=SETTLE)
    at = np.zeros(len(robot.joint_names)) if start is None else np.asarray(start, dtype=float)
    for k, q in enumerate(random_positions(robot, poses, rng)):
        steps += [limited_move(robot, at, q, move_time), settle,
                  Hold(ramp_time, push(max_force, push_direction(k, rng)))]
        at = q
    for speed in speeds:
        for k, q in enumerate(random_positions(robot, moving_poses + 1, rng)):
            peak = push(max_force, push_direction(k - 1, rng)) if k else np.zeros(6)
            steps += [limited_move(robot, at, q, move_time), settle,
                      *sway(robot, q, speed, frequency, rng, peak)]
            at = q
    return steps


def limited_move(robot, start, target, move_time):
    """Move from start to target in move_time, or slower where a joint's speed limit says."""
    model = robot.model
    duration = move_time
    for k, (a, b) in enumerate(zip(start, target)):
        limit = model.velocityLimit[model.joints[k + 1].idx_v]
        if np.isfinite(limit) and limit > 0:
            duration = max(duration, MIN_JERK_PEAK * abs(b - a) / limit)
    return Move(np.asarray(target, dtype=float), duration)


def push(force, direction):
    return np.concatenate([force * direction, np.zeros(3)])


def sway(robot, q, speed, frequency, rng, peak_wrench):
    """
    Sway every joint from pose q at peak speed `speed` [rad/s]: (settling, moving) steps.

    Each joint swings toward the middle of its range where it has limits (so the sway stays
    inside them), in a random direction where it has none.
    """
    model = robot.model
    sign = rng.choice([-1.0, 1.0], size=len(q))
    for k in range(len(q)):
        joint = model.joints[k + 1]
        if joint.nq == 1 and np.isfinite(model.upperPositionLimit[joint.idx_q]):
            middle = 0.5 * (model.lowerPositionLimit[joint.idx_q]
                            + model.upperPositionLimit[joint.idx_q])
            sign[k] = 1.0 if q[k] < middle else -1.0
    amplitude = sign * speed / (2.0 * math.pi * frequency)
    return (Sway(amplitude, frequency, SETTLE_TIME, phase=SETTLE),
            Sway(amplitude, frequency, SWAY_PERIODS / frequency - SETTLE_TIME, peak_wrench,
                 SETTLE_TIME, f'{MOVING} {speed:g}'))


# The simulated arm's mount [deg about base x]: gravity then excites every sensor, the
# base-yaw one too (the sim node's default, the demo's, the harnesses').
MOUNT_TILT = 20.0


def mount_gravity(tilt_deg):
    """
    Gravity in base coordinates for a base mounted tilted by tilt_deg about its x axis.

    Upright (0 deg), the base-yaw joint never sees torque about its axis and cannot be
    calibrated; a tilted mount makes gravity excite it.
    """
    a = math.radians(tilt_deg)
    g = -STANDARD_GRAVITY[2]
    # The base is rotated by Rx(a) in the world; world gravity (0, 0, -g) in base axes is
    # Rx(a)^T (0, 0, -g).
    return (0.0, -g * math.sin(a), -g * math.cos(a))
