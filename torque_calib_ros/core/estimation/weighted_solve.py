"""
Noise-weighted least squares of A F = y (eq. 23 with weights), damped near singularity.

WeightedSolve's per-sample methods (__call__, condition, weighted) are the reference: the
readable form, what the estimator's 1 kHz step runs. Its *_many methods are the fast form
of the same algebra over a stack of samples (estimate_many, the fit's folds), checked
against the reference by test_estimation_many. Both forms take the column scale, the
damping threshold and the damping rule from here, so they cannot drift apart.
"""
import math

import numpy as np

from torque_calib_ros.core.estimation.small_linalg import eigenvalues, inverse

DEFAULT_MAX_CONDITION = 1e3
# Added to a row's squared norm so that a zero row (a sensor that sees nothing at this pose)
# stays zero instead of dividing by 0.
_TINY = np.finfo(float).tiny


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


class WeightedSolve:
    """
    Minimise sum ((a x - y) / sigma)^2: eq. 23 with weights, the BLUE for independent noise.

    Also the geometric condition of a: with unit rows and unit-consistent columns, rows
    normalised so a quiet sensor does not look like a singularity, force columns over a
    characteristic length (column_scale) so N and N m weigh alike; this is what a singular
    pose raises. Above max_condition the normal equations are Tikhonov-damped (damping).
    On a 6 x 6 system the call overhead is the cost: the reference's condition is one
    eigenvalue call, its undamped solve one inverse (small_linalg), each product a BLAS dot.
    """

    def __init__(self, column_scale, max_condition=DEFAULT_MAX_CONDITION):
        column_scale = np.asarray(column_scale, dtype=float)
        self.max_condition = max_condition
        self.scale_squared = column_scale * column_scale
        self.gram_scale = np.outer(column_scale, column_scale)

    def damps(self, condition):
        """Whether a system of this geometric condition (or array of them) is damped."""
        return condition > self.max_condition

    def __call__(self, a, y, sigma):
        """Solve one system (the reference): -> (x, covariance, condition, damped)."""
        condition = self.condition(a)
        damped = self.damps(condition)
        return self.weighted(a, y, sigma, damped) + (condition, damped)

    def condition(self, a):
        """Return the geometric condition of rows a (m, n), the reference (see the class)."""
        geometric = (a.T * (1.0 / ((a * a).dot(self.scale_squared) + _TINY))).dot(a)
        geometric *= self.gram_scale
        eig = eigenvalues(geometric)
        low, high = float(eig[0]), float(eig[-1])
        return math.sqrt(high / low) if low > 0 else math.inf

    def weighted(self, a, y, sigma, damped):
        """Return (x, covariance), Tikhonov-damped if `damped`: the reference weighted solve."""
        weighted = a.T * (1.0 / (sigma * sigma))
        gram = weighted.dot(a)
        rhs = weighted.dot(y)
        if damped:
            normal, vec = np.linalg.eigh(gram)
            gain = 1.0 / (normal + damping(normal.sum(), len(normal), self.max_condition))
            cov = (vec * (normal * gain * gain)).dot(vec.T)
            return vec.dot(gain * vec.T.dot(rhs)), cov
        cov = inverse(gram)
        return cov.dot(rhs), cov

    def conditions_many(self, a):
        """Fast form of condition: the geometric condition of each (m, n) in a (N, m, n)."""
        weights = 1.0 / ((a * a) @ self.scale_squared + _TINY)
        gram = np.swapaxes(a * weights[..., None], -1, -2) @ a
        gram *= self.gram_scale
        eig = np.linalg.eigvalsh(gram)
        with np.errstate(divide='ignore', invalid='ignore'):
            ratio = np.sqrt(eig[:, -1] / eig[:, 0])
        return np.where(eig[:, 0] > 0, ratio, np.inf)

    def weighted_many(self, a, y, sigma, condition, covariance=True):
        """
        Fast form of weighted, damped by damps(condition): (x, cov, damped), a sample axis.

        a (N, m, n), y (N, m), sigma (m,). The damped covariance is written as
        (G + d I)^-1 G (G + d I)^-1, the reference's eigen-form of the same matrix.
        covariance=False: x by a solve, not the inverse (rounding apart the same), cov None.
        """
        aw = a / sigma[:, None]
        awt = np.swapaxes(aw, -1, -2)
        normal = awt @ aw
        size = normal.shape[-1]
        damped = self.damps(condition)
        some = np.flatnonzero(damped)
        term = damping(np.trace(normal[some], axis1=-2, axis2=-1), size, self.max_condition)
        normal_damped = normal.copy()
        normal_damped[some] += np.eye(size) * term[:, None, None]
        rhs = awt @ (y / sigma)[..., None]
        if not covariance:
            return np.linalg.solve(normal_damped, rhs)[..., 0], None, damped
        inv = np.linalg.inv(normal_damped)
        cov = inv.copy()
        cov[some] = inv[some] @ normal[some] @ inv[some]
        x = (inv @ rhs)[..., 0]
        return x, cov, damped

    def solve_many(self, a, y, sigma, covariance=True):
        """Fast form of __call__ over N systems: -> (x, covariance, conditions, damped)."""
        condition = self.conditions_many(a)
        x, cov, damped = self.weighted_many(a, y, sigma, condition, covariance)
        return x, cov, condition, damped
