"""
Noise-weighted least squares of A F = y (eq. 23 with weights), damped near singularity.

`solve` is the one definition, compiled (core.compiled): the estimator's 1 kHz step calls
it on one system, `solve_many` is the same function in a loop over a stack of systems
(estimate_many, the fit's folds). test_weighted_solve checks it against numpy's least
squares and the damped normal equations solved by numpy.
"""
import numpy as np

from torque_calib_ros.core.compiled import kernel

DEFAULT_MAX_CONDITION = 1e3
# Added to a row's squared norm so that a zero row (a sensor that sees nothing at this pose)
# stays zero instead of dividing by 0.
_TINY = np.finfo(float).tiny


@kernel
def damping(trace, size, max_condition):
    """Return the Tikhonov term of a normal matrix: its mean eigenvalue over max_condition."""
    # Bounds the damped matrix's condition near max_condition whatever the units of F.
    return trace / size / max_condition


def column_scale(kin, force_only):
    """
    Return the geometric condition's column scale from the kinematics at the zero pose.

    Force columns are divided by a characteristic length of the arm (the RMS distance of the
    sensors from the ee) so that N and N m weigh alike; 1 for a force-only system.
    """
    length = float(np.sqrt(np.mean(np.sum((kin.sensor_position - kin.ee_position)**2,
                                          axis=1)))) or 1.0
    return np.ones(3) if force_only else np.array([1.0 / length] * 3 + [1.0] * 3)


@kernel
def condition(a, scale_squared, gram_scale):
    """
    Return the geometric condition of rows a (m, n): what a singular pose raises.

    With unit rows and unit-consistent columns: rows normalised so that a quiet sensor does
    not look like a singularity, force columns over a characteristic length (column_scale)
    so that N and N m weigh alike.
    """
    n = a.shape[1]
    geometric = np.zeros((n, n))
    for i in range(a.shape[0]):
        norm = _TINY
        for c in range(n):
            norm += a[i, c] * a[i, c] * scale_squared[c]
        for c in range(n):
            for d in range(n):
                geometric[c, d] += a[i, c] * a[i, d] / norm
    eig = np.linalg.eigvalsh(geometric * gram_scale)
    return np.sqrt(eig[-1] / eig[0]) if eig[0] > 0 else np.inf


@kernel
def weighted(a, y, sigma, damped, max_condition, x, cov):
    """
    Minimise sum ((a x - y) / sigma)^2 into x (n,) and its covariance cov (n, n).

    The BLUE for independent noise; Tikhonov-damped if `damped` (damping), the covariance
    then that of the damped estimate, (G + d I)^-1 G (G + d I)^-1 in eigen-form.
    """
    m, n = a.shape
    gram = np.zeros((n, n))
    rhs = np.zeros(n)
    for i in range(m):
        w = 1.0 / (sigma[i] * sigma[i])
        for c in range(n):
            rhs[c] += a[i, c] * w * y[i]
            for d in range(n):
                gram[c, d] += a[i, c] * w * a[i, d]
    if damped:
        normal, vec = np.linalg.eigh(gram)
        gain = 1.0 / (normal + damping(normal.sum(), n, max_condition))
        projected = gain * (vec.T @ rhs)
        x[:] = vec @ projected
        cov[:] = (vec * (normal * gain * gain)) @ vec.T
    else:
        cov[:] = np.linalg.inv(gram)
        x[:] = cov @ rhs


@kernel
def solve(a, y, sigma, scale_squared, gram_scale, max_condition, x, cov):
    """Solve one system into x, cov; -> (geometric condition, damped)."""
    cond = condition(a, scale_squared, gram_scale)
    damped = cond > max_condition
    weighted(a, y, sigma, damped, max_condition, x, cov)
    return cond, damped


@kernel
def solve_many(a, y, sigma, scale_squared, gram_scale, max_condition, x, cov, cond, damped):
    """`solve` of each system of a stack: a (N, m, n), y (N, m), sigma (m,)."""
    for k in range(len(a)):
        cond[k], damped[k] = solve(a[k], y[k], sigma, scale_squared, gram_scale,
                                   max_condition, x[k], cov[k])


class WeightedSolve:
    """The solve's constants for one estimator: its column scale and damping threshold."""

    def __init__(self, column_scale, max_condition=DEFAULT_MAX_CONDITION):
        column_scale = np.asarray(column_scale, dtype=float)
        self.max_condition = float(max_condition)
        self.scale_squared = column_scale * column_scale
        self.gram_scale = np.outer(column_scale, column_scale)

    def __call__(self, a, y, sigma):
        """Solve one system: -> (x, covariance, condition, damped)."""
        n = a.shape[1]
        x, cov = np.empty(n), np.empty((n, n))
        cond, damped = solve(a, y, sigma, self.scale_squared, self.gram_scale,
                             self.max_condition, x, cov)
        return x, cov, cond, damped

    def weighted(self, a, y, sigma, damped):
        """Return (x, covariance) of one system, Tikhonov-damped if `damped`."""
        n = a.shape[1]
        x, cov = np.empty(n), np.empty((n, n))
        weighted(a, y, sigma, damped, self.max_condition, x, cov)
        return x, cov

    def solve_many(self, a, y, sigma):
        """Solve N systems a (N, m, n), y (N, m): -> (x, covariance, conditions, damped)."""
        count, _, n = a.shape
        x, cov = np.empty((count, n)), np.empty((count, n, n))
        cond, damped = np.empty(count), np.empty(count, dtype=np.bool_)
        solve_many(np.ascontiguousarray(a), np.ascontiguousarray(y), sigma, self.scale_squared,
                   self.gram_scale, self.max_condition, x, cov, cond, damped)
        return x, cov, cond, damped
