"""
Which static poses to calibrate in: an optimal experiment per sensor, the worst one served.

Each sample adds one row [L_i, 1] to sensor i's regressor (eq. 7 with its bias), so the
information of a set of samples about sensor i is M_i = sum phi phi^T / sigma^2 and the
expected covariance of [C_i, b_i] is its inverse. The plan is chosen from random candidate
poses (within the joint limits, every load case at each) in two steps: a greedy start that
maximises sum_i log det M_i (D-optimality of every sensor, their geometric mean, so no sensor
is ignored), then exchanges that minimise the worst standard-error ratio (a p-norm, p = 10)
over all sensors and all actual-frame parameters, against a random design of the same size
(max-min: the worst sensor is served, not the average). Rank-one updates keep every exchange
cheap.

Units: the gauge noise is given as a torque about the sensing axis [N m]; a sensor is planned
at its nominal frame with gamma = 1, so the expected errors of gamma (relative), the axis tilt
and the offset do not depend on the gauge's own scale. No ROS here.
"""
from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy as np

from torque_calib_ros.core.calibration.identifiability import (rank_deficiency_reason,
                                                               uncertainty_reason,
                                                               unexcited_force_axis)
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.robot import LIMIT_MARGIN, LoadModel
from torque_calib_ros.core.sensor_model.actual_frame import actual_frame_covariance
from torque_calib_ros.core.sensor_model.compliance import fit_compliance, regressor
from torque_calib_ros.core.sensor_model.nominal import DEFAULT_NOISE

# N m, one sigma: a typical joint torque sensor's (the sim's default too).
DEFAULT_NOISE_TORQUE = DEFAULT_NOISE
CANDIDATE_POSES = 1500
EXCHANGE_PASSES = 8
WORST_NORM = 10
# At the nominal frame (gamma = 1, no tilt, no offset) eqs. 13-17 linearise to a selection:
# gamma <- Ctz, alpha_x <- Cty, alpha_y <- -Ctx, l_x <- Cfy, l_y <- -Cfx.
FRAME_COLUMNS = np.array([5, 4, 3, 1, 0])
NOMINAL_COMPLIANCE = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
# Prior information, in units of one average candidate row: a whisper that makes the
# greedy start well defined, and a wall on a coefficient the fit fixes by a constraint.
RIDGE = 1e-6
FIXED = 1e6
# The smallest move between two planned poses that a still detector notices [rad].
MIN_MOVE = 0.05
# A revolute joint at q and q + 2 pi is the same pose: candidates stay within one turn.
HALF_TURN = math.pi


@dataclass(frozen=True)
class PlannedPose:
    positions: np.ndarray
    load_kg: float
    load_com: Tuple[float, float, float]


@dataclass
class SensorOutlook:
    """What the plan lets a fit say about one sensor, before any data is taken."""

    name: str
    identifiable: bool
    reason: Optional[str]          # why not, and what to do (the fit's own words)
    note: Optional[str] = None     # a limit the fit will live with
    frame_std: Optional[np.ndarray] = None   # expected 1 sigma of gamma (rel.), ax, ay, lx, ly
    random_ratio: Optional[np.ndarray] = None  # frame_std / that of random poses, same count


@dataclass
class Plan:
    joint_names: list
    poses: list
    outlook: list
    noise_torque: float
    load_moves: int


def load_cases(load_kg, load_coms):
    """Unloaded first, then the weight at each centre of mass (ee frame)."""
    return [(0.0, (0.0, 0.0, 0.0))] + [(float(load_kg), tuple(float(c) for c in com))
                                       for com in load_coms]


def joint_ranges(robot, limits=None):
    """Give the sampling range per joint: the URDF limits within one turn, or a keep-out."""
    lower, upper = robot.position_limits()
    lower = np.maximum(lower + LIMIT_MARGIN, -HALF_TURN)
    upper = np.minimum(upper - LIMIT_MARGIN, HALF_TURN)
    for k, (lo, hi) in robot.keep_outs(limits).items():
        lower[k], upper[k] = lo, hi
    return lower, upper


def random_poses(robot, count, rng, limits=None):
    lower, upper = joint_ranges(robot, limits)
    return rng.uniform(lower, upper, size=(count, len(lower)))


def candidate_rows(load_model, poses, cases):
    """Regressor rows (P * C, sensors, 7): every pose with every load case, pose-major."""
    robot = load_model.robot
    rows = []
    for q in poses:
        kin = load_model.evaluate(robot.configuration(q))
        maps = kin.wrench_maps()
        for mass, com in cases:
            loads = maps @ kin.point_mass_wrench(mass, com, robot.gravity) + kin.link_load
            rows.append(regressor(loads))
    return np.array(rows)


def _outlook_of_pool(name, rows):
    """Judge identifiability on all candidates: a trap no choice of poses can avoid."""
    fit = fit_compliance(rows[:, :6], np.zeros(len(rows)))
    if fit.rank == 7:
        return SensorOutlook(name, True, None), None
    k = unexcited_force_axis(fit)
    if k == 2 and fit.rank == 6:
        return (SensorOutlook(name, True, None, note='force along the nominal z axis never '
                              'excited: axial sensitivity will be assumed zero (tilt the mount '
                              'to measure it)'), k)
    return SensorOutlook(name, False, rank_deficiency_reason(rows[:, :6], fit)), None


class _Design:
    """Per-sensor inverse information of the chosen rows, with rank-one updates."""

    def __init__(self, prior):
        self.inverse = np.linalg.inv(prior)   # (S, 7, 7)

    def gains(self, rows):
        """Variance decrease of each frame parameter for adding each row: (K, S, 5)."""
        u = np.einsum('sij,ksj->ksi', self.inverse, rows)
        denominator = 1.0 + np.einsum('ksi,ksi->ks', rows, u)
        return u[:, :, FRAME_COLUMNS]**2 / denominator[:, :, None], u, denominator

    def log_det_gain(self, rows):
        u = np.einsum('sij,ksj->ksi', self.inverse, rows)
        return np.log1p(np.einsum('ksi,ksi->ks', rows, u)).sum(axis=1)

    def update(self, row, sign=1.0):
        """Add (sign +1) or remove (-1) one row for every sensor."""
        u = np.einsum('sij,sj->si', self.inverse, row)
        denominator = 1.0 + sign * np.einsum('si,si->s', row, u)
        self.inverse -= sign * np.einsum('si,sj->sij', u, u) / denominator[:, None, None]

    @property
    def variances(self):
        return np.diagonal(self.inverse, axis1=1, axis2=2)[:, FRAME_COLUMNS]


def _choose(rows, count, prior, reference, unloaded, min_unloaded, passes):
    """Greedy D-optimal start, then exchanges on the worst variance ratio."""
    design = _Design(prior)
    chosen = []
    for k in range(count):
        gain = design.log_det_gain(rows)
        gain[chosen] = -np.inf
        if min_unloaded - unloaded[chosen].sum() >= count - k:
            gain[~unloaded] = -np.inf
        best = int(np.argmax(gain))
        chosen.append(best)
        design.update(rows[best])

    def worst(variances):
        # The p-norm of the standard-error ratios: near their maximum, yet a change to any
        # parameter still counts (a pure max stalls once one parameter binds).
        ratio = variances / reference
        return np.mean(ratio**(WORST_NORM / 2), axis=(-2, -1))

    score = worst(design.variances)
    for _ in range(passes):
        improved = False
        for slot in range(count):
            old = chosen[slot]
            design.update(rows[old], -1.0)
            gains = design.gains(rows)[0]
            trial = worst(design.variances[None] - gains)
            trial[chosen] = np.inf
            if unloaded[old] and unloaded[chosen].sum() <= min_unloaded:
                trial[~unloaded] = np.inf
            best = int(np.argmin(trial))
            if trial[best] < score * (1.0 - 1e-9):
                chosen[slot], score, improved = best, trial[best], True
            design.update(rows[chosen[slot]])
        if not improved:
            break
    return chosen


def information_prior(rows, fixed_columns):
    """Prior information per sensor (S, 7, 7): RIDGE of an average row, FIXED where fixed."""
    scale = np.mean(rows**2, axis=0)                     # (S, 7)
    scale[scale <= 0] = 1.0
    weight = np.full(scale.shape, RIDGE)
    for s, column in fixed_columns.items():
        weight[s, column] = FIXED
    return np.einsum('si,ij->sij', weight * scale, np.eye(7))


def expected_frame_std(rows, noise_torque, prior):
    """Return the expected 1 sigma of [gamma (relative), ax, ay, lx, ly] per sensor (S, 5)."""
    info = np.einsum('ksi,ksj->sij', rows, rows) + prior
    std = []
    for s in range(info.shape[0]):
        cov = noise_torque**2 * np.linalg.inv(info[s])
        frame_cov = actual_frame_covariance(NOMINAL_COMPLIANCE, cov[:6, :6])
        std.append(np.sqrt(np.clip(np.diag(frame_cov), 0.0, None)))
    return np.array(std)


def _order(poses, start):
    """
    Visit poses nearest-first (largest joint move), starting from `start`.

    The first pose is never `start` itself: after a load change the calibrate node samples
    again only once the arm has moved, and the plan may hold one pose under two loads.
    """
    left, order, here = list(range(len(poses))), [], np.asarray(start, dtype=float)
    while left:
        moves = [j for j in left if float(np.max(np.abs(poses[j] - here))) > MIN_MOVE]
        k = min(moves if moves and not order else left,
                key=lambda j: float(np.max(np.abs(poses[j] - here))))
        order.append(k)
        left.remove(k)
        here = poses[k]
    return order


def _plan_outlook(names, pool_outlook, rows, std, ratio, noise_torque):
    outlook = []
    for s, name in enumerate(names):
        pool = pool_outlook[s]
        if not pool.identifiable:
            outlook.append(pool)
            continue
        loads = rows[:, s, :6]
        readings = loads @ NOMINAL_COMPLIANCE
        reason = uncertainty_reason(loads, readings, noise_torque, std[s], 1.0)
        outlook.append(SensorOutlook(name, reason is None, reason, pool.note, std[s], ratio[s]))
    return outlook


def plan_poses(robot, layout, count, load_kg, load_coms, limits=None,
               noise_torque=DEFAULT_NOISE_TORQUE, seed=0, candidates=CANDIDATE_POSES,
               passes=EXCHANGE_PASSES):
    """Choose `count` static samples (pose and load case) and say what they will determine."""
    if count < 12:
        raise InputError(f'-n must be at least 12 (a fit needs 12 samples), got {count}')
    if count > candidates:
        raise InputError(f'-n must be at most {candidates} (the candidate poses), got {count}')
    if not (math.isfinite(load_kg) and load_kg > 0.0):
        raise InputError(f'--load-kg must be > 0 kg, got {load_kg:g}')
    if not (math.isfinite(noise_torque) and noise_torque > 0.0):
        raise InputError(f'--noise must be > 0 N m, got {noise_torque:g}')
    load_model = LoadModel(robot, layout)
    rng = np.random.default_rng(seed)
    cases = load_cases(load_kg, load_coms)
    poses = random_poses(robot, candidates, rng, limits)
    rows = candidate_rows(load_model, poses, cases)            # (P * C, S, 7)
    names = load_model.sensor_names
    pool, fixed = [], {}
    for s, name in enumerate(names):
        outlook, column = _outlook_of_pool(name, rows[:, s])
        pool.append(outlook)
        if column is not None:
            fixed[s] = column
    active = [s for s, o in enumerate(pool) if o.identifiable]
    prior = information_prior(rows, fixed)
    # A random design of `count` samples: the candidates' mean information, scaled.
    mean_info = np.einsum('ksi,ksj->sij', rows, rows) * (count / len(rows)) + prior
    reference = np.diagonal(np.linalg.inv(mean_info), axis1=1, axis2=2)[:, FRAME_COLUMNS]
    case_of = np.tile(np.arange(len(cases)), len(poses))
    unloaded = case_of == 0
    min_unloaded = math.ceil(count / (2 * len(cases)))
    if active:
        chosen = _choose(rows[:, active], count, prior[active], reference[active], unloaded,
                         min_unloaded, passes)
    else:
        chosen = list(range(count))
    chosen_rows = rows[chosen]
    std = expected_frame_std(chosen_rows, noise_torque, prior)
    ratio = std / np.sqrt(reference) / noise_torque
    outlook = _plan_outlook(names, pool, chosen_rows, std, ratio, noise_torque)
    planned, here = [], np.zeros(len(robot.joint_names))
    for case in range(len(cases)):
        group = [k for k in chosen if case_of[k] == case]
        group_poses = [poses[k // len(cases)] for k in group]
        for k in _order(group_poses, here):
            planned.append(PlannedPose(group_poses[k], *cases[case]))
            here = group_poses[k]
    moves = len({(p.load_kg, p.load_com) for p in planned}) - 1
    return Plan(list(robot.joint_names), planned, outlook, noise_torque, moves)


def design_frame_std(robot, layout, positions, load_kg, load_com,
                     noise_torque=DEFAULT_NOISE_TORQUE):
    """Return the expected 1 sigma per sensor (S, 5) of any samples, e.g. random ones."""
    load_model = LoadModel(robot, layout)
    rows = []
    for q, mass, com in zip(positions, load_kg, load_com):
        rows.append(regressor(load_model.theoretical_loads(robot.configuration(q), mass, com)))
    rows = np.array(rows)
    fixed = {}
    for s in range(rows.shape[1]):
        _, column = _outlook_of_pool('', rows[:, s])
        if column is not None:
            fixed[s] = column
    return expected_frame_std(rows, noise_torque, information_prior(rows, fixed))
