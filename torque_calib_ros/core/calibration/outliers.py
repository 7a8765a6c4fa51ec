"""
Calibration samples that no consistent model explains: found, named, and left out.

A wrong load on the record (the weight forgotten, the wrong centre of mass) moves every
sensor's residual in the same sample; a bump or a glitch moves one or a few. Each sensor's
compliance is fitted robustly (iteratively reweighted least squares with Tukey's
redescending biweight, so gross errors get zero weight instead of being spread over the
parameters); a sample is an outlier when one sensor's standardized residual is far beyond
its robust noise, or when the sum across sensors is beyond the chi-square law of clean
data. More than MAX_FRACTION of the samples is not excluded: that is a data problem for
the operator, and the fit says so instead.
"""
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from torque_calib_ros.core.errors import InputError

# Never drop more than this fraction of the samples without the operator's say.
MAX_FRACTION = 0.1
# Tukey biweight tuning (95 % efficiency under Gaussian noise) and its IRLS iterations.
TUKEY_C = 4.685
IRLS_ITERATIONS = 30
# A sensor's iterations stop once a step moves none of its residuals by this fraction of
# its sigma: they converge by about 6x a step, so what the rest would add (a fifth of the
# last step) is below the jitter of the solves' own rounding, which never settles.
IRLS_TOLERANCE = 1e-9
# MAD -> sigma for Gaussian noise.
MAD_SCALE = 1.4826
# One sensor this many robust sigmas off: a glitch, not noise (1 in 1e15 per value).
SINGLE_CUTOFF = 8.0
# Sum over sensors beyond the chi-square quantile at this probability: a wrong load.
SAMPLE_FALSE_ALARM = 1e-6
# Below this many samples per fitted parameter (7 per sensor) a robust scale is not
# reliable and the search is not made.
MIN_SAMPLES_PER_PARAMETER = 10


@dataclass(frozen=True)
class Excluded:
    index: int      # position in the Samples given
    row: int        # line of the samples file (header = 1)
    reason: str


def _weighted_solve(columns, z, weights):
    """
    Residuals of the weighted least squares of z (M,) on columns (p, M) (rows of phi^T).

    By the normal equations of the column-scaled system, solved by lstsq (the minimum-norm
    solution where columns are dependent): the residuals are those of lstsq on the samples.
    """
    weighted = columns * weights
    beta = np.linalg.lstsq(weighted @ columns.T, weighted @ z, rcond=None)[0]
    return z - beta @ columns


def _robust_fits(phi, z):
    """
    Return (residuals (n, M), robust sigmas (n,)) of the Tukey-IRLS fit of each sensor.

    phi (n, M, p), z (n, M): every sensor's iterations side by side. A sensor whose robust
    spread comes out zero stops there with the residuals it had, and sigma 0; one whose
    residuals have settled (IRLS_TOLERANCE) stops with them.
    """
    scale = np.sqrt(np.mean(phi**2, axis=1))
    scale[scale == 0.0] = 1.0
    columns = np.ascontiguousarray(np.swapaxes(phi / scale[:, None, :], 1, 2))   # (n, p, M)
    residual = np.array([_weighted_solve(c, y, 1.0) for c, y in zip(columns, z)])
    sigma = np.zeros(len(z))
    active = np.arange(len(z))
    for _ in range(IRLS_ITERATIONS):
        if not active.size:
            break
        part = residual[active]
        sigma[active] = MAD_SCALE * np.median(np.abs(part - np.median(part, axis=1)[:, None]),
                                              axis=1)
        active = active[sigma[active] > 0.0]
        moving = []
        for k in active:
            u = residual[k] / (TUKEY_C * sigma[k])
            weights = np.where(np.abs(u) < 1.0, (1.0 - u * u)**2, 0.0)
            step = _weighted_solve(columns[k], z[k], weights)
            if np.max(np.abs(step - residual[k])) > IRLS_TOLERANCE * sigma[k]:
                moving.append(k)
            residual[k] = step
        active = np.array(moving, dtype=int)
    return residual, sigma


def _chi2_quantile(dof, false_alarm):
    """Wilson-Hilferty upper quantile (no scipy in the core)."""
    z = NormalDist().inv_cdf(1.0 - false_alarm)
    return dof * (1.0 - 2.0 / (9.0 * dof) + z * np.sqrt(2.0 / (9.0 * dof)))**3


def find_outliers(loads, readings, rows=None, names=None):
    """
    Find the samples to exclude: loads (M, n, 6), readings (M, n); -> list of Excluded.

    rows: the samples file's line of each sample (default: in order after the header);
    names: the sensors' names, for the reasons. Raises InputError when more than
    MAX_FRACTION of the samples would go.
    """
    m, n = readings.shape
    if m < MIN_SAMPLES_PER_PARAMETER * loads.shape[2] + MIN_SAMPLES_PER_PARAMETER:
        return []
    rows = np.arange(2, m + 2) if rows is None else np.asarray(rows)
    names = names or [f'sensor {k + 1}' for k in range(n)]
    standardized = np.zeros((m, n))
    phi = np.concatenate([np.swapaxes(loads, 0, 1), np.ones((n, m, 1))], axis=2)
    residual, sigma = _robust_fits(phi, np.ascontiguousarray(readings.T, dtype=float))
    for k in np.flatnonzero(sigma > 0.0):
        # Residuals of a fit are smaller than the noise by the parameters it used up.
        standardized[:, k] = residual[k] / (sigma[k] * np.sqrt(m / (m - phi.shape[2])))
    # Sensors whose robust fit has no spread (a constant reading) carry no evidence.
    informative = np.any(standardized != 0.0, axis=0)
    total = np.sum(standardized**2, axis=1)
    limit = _chi2_quantile(max(int(informative.sum()), 1), SAMPLE_FALSE_ALARM)
    excluded = []
    beyond = np.abs(standardized) > SINGLE_CUTOFF
    for j in np.flatnonzero(beyond.any(axis=1) | (total > limit)):
        off = np.flatnonzero(beyond[j])
        if len(off) == 1 and total[j] - standardized[j, off[0]]**2 <= limit:
            reason = (f'{names[off[0]]} is {abs(standardized[j, off[0]]):.0f} sigma off the '
                      'model, the others agree: a bump or a glitch')
        elif len(off) or total[j] > limit:
            reason = (f'{len(off)} of {n} sensors beyond {SINGLE_CUTOFF:g} sigma, together '
                      f'{total[j]:.0f} > {limit:.0f}: a wrong load on the record or a push')
        else:
            continue
        excluded.append(Excluded(int(j), int(rows[j]), reason))
    if len(excluded) > MAX_FRACTION * m:
        listed = ', '.join(str(e.row) for e in excluded[:10])
        raise InputError(f'{len(excluded)} of {m} samples look like outliers (rows {listed}'
                         f'{", ..." if len(excluded) > 10 else ""}), more than the '
                         f'{MAX_FRACTION:.0%} the fit excludes by itself: check the recorded '
                         'loads and the gauges, then remove the bad samples')
    return excluded
