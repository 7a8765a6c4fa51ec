"""
Readings bilinear in the sensors' compliances and a few shared parameters: a joint fit.

Every sensor i reads z_i,m = C_i . L_i,m(phi) + b_i, with loads affine in shared
parameters phi: L_i,m(phi) = base_i,m + Y_i,m phi (the links' barycentric parameters, or
the gravity vector). For fixed phi each sensor's (C_i, b_i) is eq. 8, a linear least
squares; phi is found by Gauss-Newton on what is left (variable projection), the sensors
eliminated through the Schur complement of the normal equations. The same Schur
complement, split per sensor, is the information the data hold about phi.
"""
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.compliance import RANK_TOLERANCE

MAX_ITERATIONS = 50
# Converged when a step moves phi by less than this many of its prior widths (or scales).
STEP_TOLERANCE = 1e-9


@dataclass
class SensorBlocks:
    """Per sensor (n, P, P): the data's information about phi, by what else is unknown."""

    bias_free: np.ndarray  # only b_i unknown (C_i known)
    free: np.ndarray       # C_i and b_i unknown (what the joint fit has)


@dataclass
class BilinearFit:
    phi: np.ndarray           # (P,)
    compliance: np.ndarray    # (n, 6)
    bias: np.ndarray          # (n,)
    residual: np.ndarray      # (M, n) z - prediction, gauge units
    chi_square: float         # sum of (residual / sigma)^2, data only
    covariance: np.ndarray    # (P, P) of phi: prior and data
    blocks: SensorBlocks
    converged: bool


def weighted_sensor_fit(loads, readings, weights):
    """
    Weighted eq. 8 for one sensor: [C, b] and the pseudo-inverse of its normal matrix.

    Columns scaled to equal size, directions the data do not determine (relative singular
    value below RANK_TOLERANCE) left at zero, as in compliance.fit_compliance.
    """
    phi = np.hstack([loads, np.ones((len(loads), 1))])
    root = np.sqrt(weights)
    scale = np.sqrt(np.mean(phi**2, axis=0))
    scale[scale < 1e-12 * scale.max()] = 1.0
    u, s, vt = np.linalg.svd(phi * root[:, None] / scale, full_matrices=False)
    keep = s > RANK_TOLERANCE * s[0]
    beta = (vt[keep].T @ ((u[:, keep].T @ (readings * root)) / s[keep])) / scale
    normal_pinv = (vt[keep].T / s[keep]**2) @ vt[keep] / np.outer(scale, scale)
    return beta, normal_pinv


def _solve_sensors(base, regressor, readings, weights, phi):
    loads = base + regressor @ phi
    betas, pinvs = [], []
    for i in range(loads.shape[1]):
        beta, pinv = weighted_sensor_fit(loads[:, i], readings[:, i], weights[:, i])
        betas.append(beta)
        pinvs.append(pinv)
    betas = np.array(betas)
    prediction = np.einsum('mik,ik->mi', loads, betas[:, :6]) + betas[:, 6]
    return loads, betas, pinvs, readings - prediction


def _blocks(loads, regressor, weights, betas, pinvs):
    """Return the data information about phi per sensor and each sensor's d prediction/d phi."""
    n = loads.shape[1]
    size = regressor.shape[-1]
    bias_free = np.zeros((n, size, size))
    free = np.zeros_like(bias_free)
    gs = []
    for i in range(n):
        g = np.einsum('mkp,k->mp', regressor[:, i], betas[i, :6])   # d prediction / d phi
        w = weights[:, i]
        phi_i = np.hstack([loads[:, i], np.ones((len(w), 1))])
        d = g.T @ (g * w[:, None])
        b = phi_i.T @ (g * w[:, None])           # (7, P)
        bias_free[i] = d - np.outer(b[6], b[6]) / w.sum()
        free[i] = d - b.T @ pinvs[i] @ b
        gs.append(g)
    return SensorBlocks(bias_free, free), gs


def solve_bilinear(base, regressor, readings, sigma, phi0, prior_mean=None, prior_info=None,
                   scale=None):
    """
    Fit C_i, b_i of every sensor and the shared phi: min sum ((z - C.L(phi) - b)/sigma)^2 + prior.

    base (M, n, 6), regressor (M, n, 6, P), readings and sigma (M, n), phi0 (P,) the start.
    The prior (optional) is Gaussian: mean (P,), information (P, P). `scale` (P,) gives
    phi's natural sizes (the prior widths when there is one) for the convergence test and
    to keep the step well conditioned; directions the data and prior leave undetermined
    are not moved.
    """
    size = regressor.shape[-1]
    weights = 1.0 / np.square(sigma)
    prior_info = np.zeros((size, size)) if prior_info is None else prior_info
    prior_mean = phi0 if prior_mean is None else prior_mean
    scale = np.ones(size) if scale is None else np.asarray(scale, dtype=float)
    phi = np.array(phi0, dtype=float)

    def cost(phi, residual):
        d = phi - prior_mean
        return float(np.sum(weights * residual**2) + d @ prior_info @ d)

    state = _solve_sensors(base, regressor, readings, weights, phi)
    current = cost(phi, state[3])
    converged = False
    for _ in range(MAX_ITERATIONS):
        loads, betas, pinvs, residual = state
        blocks, gs = _blocks(loads, regressor, weights, betas, pinvs)
        # The sensors' own normal equations hold at their optimum, so the reduced gradient
        # is just sum G_i^T W r_i (variable projection).
        gradient = sum(g.T @ (weights[:, i] * residual[:, i]) for i, g in enumerate(gs))
        gradient = gradient - prior_info @ (phi - prior_mean)
        schur = blocks.free.sum(axis=0) + prior_info
        step = np.linalg.lstsq(schur * np.outer(scale, scale), gradient * scale,
                               rcond=1e-12)[0] * scale
        length = 1.0
        while length > 1e-4:
            trial = phi + length * step
            trial_state = _solve_sensors(base, regressor, readings, weights, trial)
            trial_cost = cost(trial, trial_state[3])
            if trial_cost <= current * (1.0 + 1e-12):
                break
            length /= 2.0
        else:
            converged = True   # no decrease along the step: at the minimum to working precision
            break
        phi, state, current = trial, trial_state, trial_cost
        if np.max(np.abs(length * step / scale)) < STEP_TOLERANCE:
            converged = True
            break
    loads, betas, pinvs, residual = state
    blocks, _ = _blocks(loads, regressor, weights, betas, pinvs)
    schur = blocks.free.sum(axis=0) + prior_info
    covariance = np.linalg.pinv(schur * np.outer(scale, scale), rcond=1e-12) * np.outer(
        scale, scale)
    return BilinearFit(phi=phi, compliance=betas[:, :6], bias=betas[:, 6], residual=residual,
                       chi_square=float(np.sum(weights * residual**2)), covariance=covariance,
                       blocks=blocks, converged=converged)
