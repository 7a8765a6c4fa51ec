"""
Fast form of WrenchEstimator.estimate (the reference) over a whole recording.

Each sample's A F = y is built for blocks of samples at once (core.model.kinematics_many,
the fast form of LoadModel.evaluate) and solved as a stack of small weighted normal
equations by the fast forms in weighted_solve and solution_frame; the input checks, the
gauges' scaling and every constant of the solve are the reference's own. test_estimation_many
checks these numbers against estimate() sample by sample.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np

from torque_calib_ros.core.estimation.sensor_rows import gauge_part
from torque_calib_ros.core.model.kinematics_many import BatchLoadModel, BLOCK, joined
from torque_calib_ros.core.model.robot import cross_rows, rotate_rows


@dataclass
class WrenchEstimates:
    """WrenchEstimate's numbers for N samples."""

    wrench: np.ndarray       # (N, 6) ON the tool in the requested axes and reference
    covariance: Optional[np.ndarray]   # (N, 6, 6); None when not asked for
    condition: np.ndarray    # (N,) geometric, before damping
    damped: np.ndarray       # (N,) bool


def force_rms(forces):
    """
    Return the force RMS [N] of force errors (..., 3): over every sample and axis.

    The one measure of a force error: held-out errors of a fit, phantom forces of an
    identification, errors against known wrenches.
    """
    forces = np.asarray(forces, dtype=float)
    return float(np.sqrt(np.mean(np.square(forces)))) if forces.size else float('nan')


def check_many(estimator, positions, readings, velocities, accelerations):
    """Return the inputs as arrays: check_inputs and check_motion of N samples (rows)."""
    checks, n = estimator._checks, len(positions)
    positions, readings = checks.inputs(positions, readings, n)
    return (positions, readings, checks.motion(velocities, 'velocities', n),
            checks.motion(accelerations, 'accelerations', n))


def systems(estimator, kin, readings, velocities=None):
    """
    Build (A, y) of every sample of a block: the fast form of estimator.system.

    Row i is e_i X_i F with e_i the sensor's row (C_i, or the actual frame's unit row, whose
    reading is scaled by 1 / gamma), written out in base axes; y_i less e_i . L_i,links.
    """
    e = estimator
    z = gauge_part(readings, e.usable_index, e.bias, e._scale, e.terms.friction(velocities))
    rot = kin.sensor_rotation
    weight, moment = kin.link_world[..., :3], kin.link_world[..., 3:]
    force_row = rotate_rows(rot, e.rows[:, :3])
    moment_row = rotate_rows(rot, e.rows[:, 3:])
    lever = kin.ee_position[:, None, :] - kin.sensor_position
    a = np.concatenate([force_row + cross_rows(moment_row, lever), moment_row], axis=-1)
    return a, z - np.sum(force_row * weight + moment_row * moment, axis=-1)


def solve_block(estimator, kin, a, y, covariance=True):
    """
    Fast form of estimator.solve of a block, all rows active: WrenchEstimates.

    covariance=False: the wrenches only (WrenchEstimates.covariance None).
    """
    e = estimator
    x, x_cov, cond, damped = e._solve.solve_many(a[..., :3] if e.force_only else a, y,
                                                 e.sigma, covariance)
    wrench, cov = e._frame.many(kin, x, x_cov)
    return WrenchEstimates(wrench, cov, cond, damped)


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
        a, y = systems(e, kin, readings[block],
                       None if velocities is None else velocities[block])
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
