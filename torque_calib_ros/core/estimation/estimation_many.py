"""
WrenchEstimator.estimate over a whole recording: the same numbers, in array code.

Each sample's A F = y is built for blocks of samples at once (core.kinematics_many) and
solved as a stack of small weighted normal equations: the same algebra as
core.estimation's system, geometric_condition and solve_weighted, one sample axis more.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.kinematics_many import BatchLoadModel, BLOCK, joined
from torque_calib_ros.core.model.robot import cross_rows, rotate_rows


@dataclass
class WrenchEstimates:
    """WrenchEstimate's numbers for N samples."""

    wrench: np.ndarray       # (N, 6) ON the tool in the requested axes and reference
    covariance: Optional[np.ndarray]   # (N, 6, 6); None when not asked for
    condition: np.ndarray    # (N,) geometric, before damping
    damped: np.ndarray       # (N,) bool


def check_many(estimator, positions, readings, velocities, accelerations):
    """Return the inputs as arrays; InputError names the first bad sample (from 0)."""
    joints = len(estimator.robot.joint_names)
    n = len(positions)
    checked = []
    for what, values, width in (
            ('joint positions', positions, joints),
            ('gauge readings', readings, len(estimator.sensor_names)),
            ('joint velocities', velocities, joints),
            ('joint accelerations', accelerations, joints)):
        if values is None:
            checked.append(None)
            continue
        values = np.asarray(values, dtype=float)
        if values.shape != (n, width):
            raise InputError(f'expected {n} x {width} {what}, got shape {values.shape}')
        used = values[:, estimator.usable] if what == 'gauge readings' else values
        bad = np.flatnonzero(~np.isfinite(used).all(axis=1))
        if bad.size:
            raise InputError(f'sample {bad[0]}: {what} contain NaN or inf')
        checked.append(values)
    lower, upper = estimator.robot.position_limits()
    outside = np.flatnonzero(((checked[0] < lower) | (checked[0] > upper)).any(axis=1))
    if outside.size:
        try:
            estimator.robot.check_positions(checked[0][outside[0]])
        except InputError as e:
            raise InputError(f'sample {outside[0]}: {e}') from None
    return checked


def systems(estimator, kin, readings):
    """
    Build (A, y) of every sample of a block: estimator.system with a sample axis.

    Row i is e_i X_i F with e_i the sensor's row (C_i, or the actual frame's unit row, whose
    reading is scaled by 1 / gamma), written out in base axes; y_i less e_i . L_i,links.
    """
    e = estimator
    z = (readings[:, e.usable] - e.bias) * e._scale
    rot = kin.sensor_rotation
    weight, moment = kin.link_world[..., :3], kin.link_world[..., 3:]
    force_row = rotate_rows(rot, e.rows[:, :3])
    moment_row = rotate_rows(rot, e.rows[:, 3:])
    lever = kin.ee_position[:, None, :] - kin.sensor_position
    a = np.concatenate([force_row + cross_rows(moment_row, lever), moment_row], axis=-1)
    return a, z - np.sum(force_row * weight + moment_row * moment, axis=-1)


def geometric_conditions(a, scale_squared):
    """Return the geometric condition of WeightedSolve for each (m, n) in a (N, m, n)."""
    weights = 1.0 / ((a * a) @ scale_squared + np.finfo(float).tiny)
    gram = np.swapaxes(a * weights[..., None], -1, -2) @ a
    gram *= np.sqrt(np.outer(scale_squared, scale_squared))
    eig = np.linalg.eigvalsh(gram)
    with np.errstate(divide='ignore', invalid='ignore'):
        ratio = np.sqrt(eig[:, -1] / eig[:, 0])
    return np.where(eig[:, 0] > 0, ratio, np.inf)


def solve_weighted_many(a, y, sigma, condition, max_condition, covariance=True):
    """
    core.estimation.solve_weighted of each sample: (x, cov, damped) with a sample axis.

    covariance=False: x by a solve, not the inverse (rounding apart the same), cov None.
    """
    aw = a / sigma[:, None]
    awt = np.swapaxes(aw, -1, -2)
    normal = awt @ aw
    size = normal.shape[-1]
    damped = condition > max_condition
    some = np.flatnonzero(damped)
    damping = np.trace(normal[some], axis1=-2, axis2=-1) / size / max_condition
    normal_damped = normal.copy()
    normal_damped[some] += np.eye(size) * damping[:, None, None]
    rhs = awt @ (y / sigma)[..., None]
    if not covariance:
        return np.linalg.solve(normal_damped, rhs)[..., 0], None, damped
    inverse = np.linalg.inv(normal_damped)
    cov = inverse.copy()
    cov[some] = inverse[some] @ normal[some] @ inverse[some]
    x = (inverse @ rhs)[..., 0]
    return x, cov, damped


def solve_block(estimator, kin, a, y, covariance=True):
    """
    estimator.solve of a block, all rows active: WrenchEstimates in the asked axes.

    covariance=False: the wrenches only (WrenchEstimates.covariance None).
    """
    e = estimator
    n = len(y)
    if e.force_only:
        a = a[..., :3]
        cond = geometric_conditions(a, e._solve.scale_squared)
        f, cov3, damped = solve_weighted_many(a, y, e.sigma, cond, e.max_condition,
                                              covariance)
        wrench = np.concatenate([f, np.zeros((n, 3))], axis=1)
        cov = None
        if covariance:
            cov = np.zeros((n, 6, 6))
            cov[:, :3, :3] = cov3
    else:
        cond = geometric_conditions(a, e._solve.scale_squared)
        wrench, cov, damped = solve_weighted_many(a, y, e.sigma, cond, e.max_condition,
                                                  covariance)
    if e.frame == 'ee':
        change = np.zeros((n, 6, 6))
        change[:, :3, :3] = change[:, 3:, 3:] = np.swapaxes(kin.ee_rotation, -1, -2)
    elif e.moment_about == 'frame':
        # Base axes about the base origin: m_0 = m_E + p_E x f.
        change = np.broadcast_to(np.eye(6), (n, 6, 6)).copy()
        p = kin.ee_position
        change[:, 3, 1], change[:, 3, 2] = -p[:, 2], p[:, 1]
        change[:, 4, 0], change[:, 4, 2] = p[:, 2], -p[:, 0]
        change[:, 5, 0], change[:, 5, 1] = -p[:, 1], p[:, 0]
    else:
        return WrenchEstimates(wrench, cov, cond, damped)
    return WrenchEstimates((change @ wrench[..., None])[..., 0],
                           None if cov is None else change @ cov @ np.swapaxes(change, -1, -2),
                           cond, damped)


def estimate_many(estimator, positions, readings, payload=None, velocities=None,
                  accelerations=None):
    """WrenchEstimator.estimate for N samples (rows of positions and readings)."""
    e = estimator
    positions, readings, velocities, accelerations = check_many(
        e, positions, readings, velocities, accelerations)
    if e.dynamics != 'full':
        velocities = accelerations = None
    batch = BatchLoadModel(e.loads)

    def estimate_block(start):
        block = slice(start, start + BLOCK)
        kin = batch.evaluate(positions[block],
                             None if velocities is None else velocities[block],
                             None if accelerations is None else accelerations[block])
        a, y = systems(e, kin, readings[block])
        if payload is not None and payload.mass:
            # What the payload's weight makes the gauges read is taken out before the solve.
            load = kin.point_mass_wrench(payload.mass, payload.com, e.robot.gravity)
            y = y - (a @ load[..., None])[..., 0]
        return solve_block(e, kin, a, y)

    return _joined([estimate_block(start) for start in range(0, len(positions), BLOCK)])


def _joined(parts):
    if not parts:
        return WrenchEstimates(np.zeros((0, 6)), np.zeros((0, 6, 6)), np.zeros(0),
                               np.zeros(0, dtype=bool))
    return joined(WrenchEstimates, parts)


def estimate_still(estimator, kin, positions, readings, covariance=True):
    """
    estimate_many of still samples (no payload) whose kinematics are already known.

    kin: KinematicsMany of these samples for every sensor of the estimator's calibration
    under the same load model (BatchLoadModel.evaluate_all), so several estimators on the
    same samples share one evaluation. The same numbers as estimate_many; covariance=False
    leaves the covariances out (None), the wrenches rounding apart the same.
    """
    e = estimator
    positions, readings, _, _ = check_many(e, positions, readings, None, None)

    def estimate_block(start):
        block = slice(start, start + BLOCK)
        part = kin.take(block, e.usable)
        a, y = systems(e, part, readings[block])
        return solve_block(e, part, a, y, covariance)

    return _joined([estimate_block(start) for start in range(0, len(positions), BLOCK)])
