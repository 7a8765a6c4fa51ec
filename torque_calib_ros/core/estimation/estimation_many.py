"""
WrenchEstimator.estimate over a whole recording: the same kernels in a loop over samples.

Each block of samples goes through the kernels of the per-sample step, each in its loop
form: the kinematics and loads (core.model.kinematics_many), the rows of A F = y
(sensor_rows), the weighted solve and the change of frame; the input checks and the
gauges' scaling are the step's own too. test_estimation_many checks these numbers against
estimate() sample by sample.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np

from torque_calib_ros.core.estimation.sensor_rows import gauge_part, rows_many
from torque_calib_ros.core.model.kinematics_many import joined, over_blocks


@dataclass
class WrenchEstimates:
    """WrenchEstimate's numbers for N samples."""

    wrench: np.ndarray       # (N, 6) ON the tool in the requested axes and reference
    covariance: Optional[np.ndarray]   # (N, 6, 6); None when not asked for
    condition: np.ndarray    # (N,) geometric, before damping
    damped: np.ndarray       # (N,) bool


def force_rms(forces):
    """
    Return the force RMS (per axis) [N] of force errors (..., 3): over every sample and axis.

    sqrt(mean over the samples and the 3 axes of the squared error): |F_err| RMS / sqrt(3).
    The one measure of a force error in the package: held-out errors of a fit, phantom
    forces of an identification, errors against known wrenches, the harnesses' and the
    benchmarks' figures. nan when there are no errors.
    """
    forces = np.asarray(forces, dtype=float)
    return float(np.sqrt(np.mean(np.square(forces)))) if forces.size else float('nan')


def check_many(estimator, positions, readings, velocities, accelerations):
    """Return the inputs as arrays: check_inputs and check_motion of N samples (rows)."""
    checks, n = estimator.checks, len(positions)
    positions, readings = checks.inputs(positions, readings, n)
    return (positions, readings, checks.motion(velocities, 'velocities', n),
            checks.motion(accelerations, 'accelerations', n))


def systems(estimator, kin, readings, velocities=None):
    """Build (A, y) of every sample of a block: estimator.linear_system's rows, N at once."""
    e = estimator
    z = np.ascontiguousarray(gauge_part(readings, e.usable_index, e.bias, e.scale,
                                        e.terms.friction(velocities)))
    n, m = z.shape
    a, y, dynamic = np.empty((n, m, 6)), np.empty((n, m)), np.empty((n, m))
    rows_many(e.rows, kin.sensor_rotation, kin.sensor_position, kin.ee_position,
              kin.link_world, kin.link_inertial, z, a, y, dynamic)
    return a, y


def solve_block(estimator, kin, a, y, covariance=True):
    """
    estimator.solve of each sample of a block, all rows active: WrenchEstimates.

    covariance=False: the wrenches only (WrenchEstimates.covariance None).
    """
    e = estimator
    x, x_cov, cond, damped = e.solver.solve_many(a[..., :3] if e.force_only else a, y,
                                                 e.sigma)
    wrench, cov = e.solution_frame.many(kin.ee_rotation, kin.ee_position, x, x_cov)
    return WrenchEstimates(wrench, cov if covariance else None, cond, damped)


def estimate_many(estimator, positions, readings, payload=None, velocities=None,
                  accelerations=None):
    """WrenchEstimator.estimate of N samples (rows of positions and readings)."""
    e = estimator
    positions, readings, velocities, accelerations = check_many(
        e, positions, readings, velocities, accelerations)
    if e.dynamics != 'full':
        velocities = accelerations = None
    batch = e.batch

    def estimate_block(block):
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

    return _joined(over_blocks(estimate_block, len(positions)))


def _joined(parts):
    if not parts:
        return WrenchEstimates(np.zeros((0, 6)), np.zeros((0, 6, 6)), np.zeros(0),
                               np.zeros(0, dtype=bool))
    return joined(WrenchEstimates, parts)


def estimate_still(estimator, kin, positions, readings, covariance=True):
    """
    estimate_many of still samples (no payload) whose kinematics are already known.

    kin: KinematicsMany of these samples for every sensor of the estimator's calibration
    under the same load model (BatchLoadModel.evaluate), so several estimators on the
    same samples share one evaluation. The same numbers as estimate_many; covariance=False
    leaves the covariances out (None).
    """
    e = estimator
    positions, readings, _, _ = check_many(e, positions, readings, None, None)

    def estimate_block(block):
        part = kin.take(block, e.usable)
        a, y = systems(e, part, readings[block])
        return solve_block(e, part, a, y, covariance)

    return _joined(over_blocks(estimate_block, len(positions)))
