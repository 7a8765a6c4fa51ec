"""Compliance fit of one sensor (eq. 8, plus a bias) and the Table 1 crosstalk ratio."""
from dataclasses import dataclass

import numpy as np

PARAMETER_NAMES = ('Cfx', 'Cfy', 'Cfz', 'Ctx', 'Cty', 'Ctz', 'bias')
# Singular values of the column-scaled regressor below this fraction of the largest mean a
# direction the data do not determine (exact degeneracy gives ~1e-16, noise in q ~1e-5).
RANK_TOLERANCE = 1e-4


@dataclass
class ComplianceFit:
    compliance: np.ndarray     # (6,) C_i, gauge units per N and per N m
    bias: float
    residual_rms: float
    covariance: np.ndarray     # (7, 7) of [C, bias]
    singular_values: np.ndarray  # (7,) of the column-scaled regressor, largest first
    null_space: np.ndarray     # (7, k) undetermined parameter directions (unscaled), k = 7 - rank

    @property
    def rank(self):
        return 7 - self.null_space.shape[1]

    @property
    def std_errors(self):
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))


def regressor(loads):
    """Rows [L_i,m, 1]: eq. 7 with the bias b_i the paper omits."""
    loads = np.asarray(loads, dtype=float)
    return np.hstack([loads, np.ones((len(loads), 1))])


def fit_compliance(loads, readings):
    """Least squares C_i, b_i from theoretical loads (M, 6) and gauge readings (M,): eq. 8."""
    phi = regressor(loads)
    z = np.asarray(readings, dtype=float)
    scale = np.sqrt(np.mean(phi**2, axis=0))
    tiny = scale < 1e-12 * scale.max()
    scale[tiny] = 1.0
    phi_s = phi / scale
    phi_s[:, tiny] = 0.0
    u, s, vt = np.linalg.svd(phi_s, full_matrices=False)
    keep = s > RANK_TOLERANCE * s[0]
    beta_s = vt[keep].T @ ((u[:, keep].T @ z) / s[keep])
    beta = beta_s / scale
    residual = z - phi @ beta
    dof = max(len(z) - int(keep.sum()), 1)
    sigma2 = float(residual @ residual) / dof
    # Pseudo-inverse covariance: finite along determined directions only; the null space
    # is reported separately and such a sensor is not used.
    cov_s = (vt[keep].T / s[keep]**2) @ vt[keep]
    cov = sigma2 * cov_s / np.outer(scale, scale)
    # The complement of the determined directions (also when there are fewer samples than
    # parameters, where the SVD has fewer than 7 rows).
    basis = np.linalg.qr(vt[keep].T, mode='complete')[0]
    null = basis[:, int(keep.sum()):] / scale[:, None]
    if null.size:
        null = null / np.linalg.norm(null, axis=0)
    return ComplianceFit(beta[:6], float(beta[6]), float(np.sqrt(np.mean(residual**2))),
                         cov, s, null)


def crosstalk_percent(c):
    """Table 1: max(|Cfx|, |Cfy|, |Cfz|, |Ctx|, |Cty|) / |Ctz|, in percent."""
    c = np.abs(np.asarray(c, dtype=float))
    if c[5] == 0.0:
        return float('inf')
    return float(100.0 * c[:5].max() / c[5])
