"""
Whether a run excites what identification estimates: checked before anything is written.

Two measures, each against a threshold that docs/dynamics.md ("When identify refuses a
run") justifies from what plan --excitation reaches and what the weak runs give:

- per joint, the range of positions covered and the speed reached (the 99th percentile of
  |v|: one filter spike is no motion);
- the condition number of the run's base-parameter regressor: the joint-torque regressor
  with an offset, viscous and Coulomb friction per joint that plan --excitation optimises
  (excitation.TorqueRegressor: its base columns, the identifiable combinations, found by
  QR with pivoting on random states; each column scaled to unit norm), on the run's rows.

A run below them is refused with what to move, or written with --force and a warning.
"""
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.identification.excitation import excitation_limits, TorqueRegressor
from torque_calib_ros.core.model.robot import LIMIT_MARGIN

# Each joint must cover this much of its positions [rad or m] and reach this speed [rad/s or
# m/s], or a quarter of what its URDF allows when that is less (a gripper finger's 4 cm).
# The speed is 4x the widest Coulomb smoothing identify tries (0.05 rad/s: tanh(4) = 0.999,
# the friction at its full value); over the range a link's gravity torque changes by a fifth
# of its size. Every trajectory plan --excitation gave (bundled arm and Panda, three seeds,
# budgets 0-2 s) moved each joint at least 0.24 rad at 0.23 rad/s; the weak runs of
# docs/dynamics.md stay below.
MIN_RANGE, MIN_SPEED, LIMIT_SHARE = 0.2, 0.2, 0.25
SPEED_PERCENTILE = 99.0
# Beyond this some identifiable combination is the URDF prior's alone: measured, runs up to
# 1.2e5 identify within 1.13x of the true model on another motion, runs of 5.6e6 and 7.7e6
# 11-13x (docs/dynamics.md); plan --excitation's trajectories give 7-400.
MAX_CONDITION = 1e6
CHECK_ROWS = 400      # regressor rows, evenly spaced over the run: the planner's density
SEED = 0              # of the random states that find the base columns (structure only)


@dataclass
class ExcitationCheck:
    """What a run covered, per joint, and its regressor's condition number."""

    joint_names: list
    units: list              # per joint: rad, or m for a prismatic one
    ranges: np.ndarray       # (joints,) max - min of the positions
    speeds: np.ndarray       # (joints,) SPEED_PERCENTILE of |v|
    min_range: np.ndarray    # (joints,) the thresholds
    min_speed: np.ndarray
    condition: float
    weakest: str   # the joint the least excited combination is most of (None: condition fine)

    def problems(self):
        """Return what falls short, in words (what to move); empty when nothing does."""
        out = []
        for k, name in enumerate(self.joint_names):
            unit, short = self.units[k], []
            if self.ranges[k] < self.min_range[k]:
                short.append(f'range {self.ranges[k]:.2g} of {self.min_range[k]:.2g} {unit}')
            if self.speeds[k] < self.min_speed[k]:
                short.append(f'speed {self.speeds[k]:.2g} of {self.min_speed[k]:.2g} {unit}/s')
            if short:
                out.append(f'move {name} more ({", ".join(short)})')
        # Joints short of range or speed explain a poor condition: said once, by them.
        if not out and not self.condition <= MAX_CONDITION:
            out.append(f'the regressor condition number is {self.condition:.3g} (at most '
                       f'{MAX_CONDITION:.0e}): the joints move too much alike; the least '
                       f"excited combination is mostly {self.weakest}'s: move it "
                       'independently of the others')
        return out

    @property
    def ok(self):
        return not self.problems()

    def text(self):
        """Say what the run covered in one line, and what it did not."""
        problems = self.problems()
        head = f'excitation: regressor condition number {self.condition:.3g}'
        if not problems:
            return head + ', every joint over its range and speed thresholds'
        return (head + '; the run does not excite the dynamics: ' + '; '.join(problems)
                + ' (play plan --excitation, or move them more)')

    def document(self):
        """Return the check's figures for the output file."""
        return {'condition': float(self.condition), 'max_condition': MAX_CONDITION,
                'joints': {name: {'range': float(r), 'speed': float(s),
                                  'min_range': float(mr), 'min_speed': float(ms)}
                           for name, r, s, mr, ms in zip(self.joint_names, self.ranges,
                                                         self.speeds, self.min_range,
                                                         self.min_speed)}}


def check_excitation(robot, positions, velocities, accelerations):
    """Return the ExcitationCheck of a run's rows (N, joints) on `robot`."""
    limits = excitation_limits(robot)
    lower, upper = robot.position_limits()
    allowed = (upper - lower) - 2.0 * LIMIT_MARGIN       # the URDF's (inf: continuous)
    min_range = np.minimum(MIN_RANGE, LIMIT_SHARE * allowed)
    min_speed = np.minimum(MIN_SPEED, LIMIT_SHARE * limits.velocity_limit)
    regressor = TorqueRegressor(robot, limits, np.random.default_rng(SEED))
    rows = np.unique(np.linspace(0, len(positions) - 1, CHECK_ROWS).astype(int))
    condition = regressor.condition(positions[rows], velocities[rows], accelerations[rows])
    # Pinocchio names its prismatic joints JointModelPX, PY, PZ, PrismaticUnaligned.
    units = ['m' if robot.model.joints[k + 1].shortname().startswith('JointModelP') else 'rad'
             for k in range(len(robot.joint_names))]
    weakest = (None if condition <= MAX_CONDITION else _weakest(
        regressor, positions[rows], velocities[rows], accelerations[rows], robot.joint_names))
    return ExcitationCheck(list(robot.joint_names), units, np.ptp(positions, axis=0),
                           np.percentile(np.abs(velocities), SPEED_PERCENTILE, axis=0),
                           min_range, min_speed, condition, weakest)


def _weakest(regressor, q, v, a, names):
    """Name the joint whose columns hold most of the least excited combination."""
    w = regressor.full(q, v, a)[:, regressor.columns]
    norms = np.linalg.norm(w, axis=0)
    norms[norms == 0.0] = 1.0          # a column the run never excites: all of the weakest
    direction = np.linalg.svd(w / norms, full_matrices=False)[2][-1]
    column = int(regressor.columns[np.argmax(np.abs(direction))])
    n = len(names)
    # Columns: 10 inertial per joint's body, then an offset, viscous, Coulomb per joint.
    return names[column // 10 if column < 10 * n else (column - 10 * n) % n]
