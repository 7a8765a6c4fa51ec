"""
Physically consistent least squares of the readings' dynamics, from the URDF as a prior.

Each body's 10 dynamic parameters pi are written through their log-Cholesky form theta
(Rucker and Wensing 2022): the pseudo-inertia J = U U^T with U upper triangular,
U = e^alpha [[e^d1, s12, s13, t1], [0, e^d2, s23, t2], [0, 0, e^d3, t3], [0, 0, 0, 1]], so
every theta is a body with positive mass and an inertia that is positive definite and meets
the triangle inequalities; t is the centre of mass [m] and e^(2 alpha) the mass [kg].
Pinocchio's LogCholeskyParameters maps theta to pi and gives its Jacobian (the reference);
log_cholesky here is its inverse. The data enter through one QR factor of the weighted
rows (the problem is then as small as its unknowns); the prior holds theta near the URDF's
with the widths below, so a direction the run does not excite stays at the URDF value and
is reported. Offsets and friction are linear and unconstrained: solved exactly for each
theta (LinearTerms), so the nonlinear search is over theta alone.
"""
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from torque_calib_ros.core.sensor_model.dynamics_model import pseudo_inertia

# One sigma of the prior on theta: a URDF's masses within about 50 %, its inertias' principal
# values within about a factor e, CoMs within 5 cm. Wide: a URDF is a CAD model, and a tool
# or a cable on the arm is not in it; the data decide wherever the run excites them.
ALPHA_PRIOR, SHAPE_PRIOR, COM_PRIOR = 0.25, 0.5, 0.05
# A body the URDF gives no mass: start from a gram with a loose prior on its mass.
MASSLESS, MASSLESS_PRIOR = 1e-3, 3.0
# The smallest radius of gyration a URDF body may have [m] (point masses have none).
MIN_RADIUS = 1e-3
# Data information below the prior's (1 in prior units): the direction stays at the prior.
WEAK_INFORMATION = 1.0
# Evaluations of the residual a fit may take. On the simulated arm the chosen terms' final
# fits converge within 20; candidates that lack a term the arm has, and first passes
# weighed by the calibration's noise, reach it. On a real Panda run (model error far above
# the noise) every fit reaches it, the cost still falling by about 1 % per 100 evaluations:
# the written model is then the best found, not an optimum, and the output says so.
MAX_EVALUATIONS = 400
NOT_CONVERGED = (f'the fit stopped at its limit of {MAX_EVALUATIONS} evaluations before '
                 'converging (the cost still falling): the model is the best found, not an '
                 'optimum; the held-out figures judge it as it is')


def log_cholesky(parameters):
    """
    Return theta (10,) of dynamic parameters, Pinocchio's order, made consistent if need be.

    A massless body gets MASSLESS kg; second moments about the CoM below MIN_RADIUS are
    raised to it (a URDF point mass), so that every URDF body has a theta.
    """
    mass = max(float(parameters[0]), MASSLESS)
    com = np.asarray(parameters[1:4]) / mass if parameters[0] > 0 else np.zeros(3)
    j = pseudo_inertia(np.asarray(parameters, dtype=float))
    spread = j[:3, :3] - mass * np.outer(com, com) if parameters[0] > 0 else np.zeros((3, 3))
    values, vectors = np.linalg.eigh(0.5 * (spread + spread.T))
    spread = (vectors * np.maximum(values, mass * MIN_RADIUS**2)) @ vectors.T
    j = np.block([[spread + mass * np.outer(com, com), mass * com[:, None]],
                  [mass * com[None, :], np.array([[mass]])]])
    # U U^T = J, U upper: the Cholesky factor of J with rows and columns reversed.
    flip = np.eye(4)[::-1]
    u = flip @ np.linalg.cholesky(flip @ j @ flip) @ flip
    v = u / u[3, 3]
    return np.array([np.log(u[3, 3]), np.log(v[0, 0]), np.log(v[1, 1]), np.log(v[2, 2]),
                     v[0, 1], v[1, 2], v[0, 2], v[0, 3], v[1, 3], v[2, 3]])


def parameters_of(theta):
    """Return (dynamic parameters (10,), d pi / d theta (10, 10)) of one body's theta."""
    lc = pin.LogCholeskyParameters(np.asarray(theta, dtype=float))
    return np.asarray(lc.toDynamicParameters()), np.asarray(lc.calculateJacobian())


def prior_width(urdf):
    """Return the prior's one sigma on theta for a URDF body's dynamic parameters."""
    theta = log_cholesky(urdf)
    scale = float(np.exp(np.mean(theta[1:4])))     # the body's size [m]
    alpha = ALPHA_PRIOR if urdf[0] > MASSLESS else MASSLESS_PRIOR
    return np.array([alpha, SHAPE_PRIOR, SHAPE_PRIOR, SHAPE_PRIOR, SHAPE_PRIOR * scale,
                     SHAPE_PRIOR * scale, SHAPE_PRIOR * scale, COM_PRIOR, COM_PRIOR,
                     COM_PRIOR])


@dataclass
class ReducedRows:
    """The weighted rows' QR factor: ||R x - r||^2 + rest is the data's sum of squares."""

    r_matrix: np.ndarray
    r_vector: np.ndarray
    rest: float


def reduce_rows(a, y):
    """QR-reduce weighted rows a (k, p) and y (k,) in one factor."""
    r = np.linalg.qr(np.column_stack([a, y]), mode='r')
    p = a.shape[1]
    return ReducedRows(r[:p, :p], r[:p, p], float(r[p, p]**2) if r.shape[0] > p else 0.0)


@dataclass
class FitResult:
    parameters: np.ndarray     # (10 nb,) the bodies' dynamic parameters
    linear: np.ndarray         # the linear unknowns (offsets, friction) in their order
    information: np.ndarray    # eigenvalues of the data information, prior units
    vectors: np.ndarray        # their eigenvectors (10 nb, 10 nb), scaled theta
    converged: bool            # False: stopped at MAX_EVALUATIONS, the cost still falling


class LinearTerms:
    """
    The linear unknowns l (offsets, friction) solved exactly for any bodies' pi.

    min_l ||R_pi pi + R_lin l - r|| is a linear least squares for each pi: with R_lin's
    SVD U S V^T (rank k), l(pi) = V_k S_k^-1 U_k^T (r - R_pi pi), the minimum-norm solution
    when the run leaves some of l undetermined, and what remains of the data's residual
    is U_rest^T (R_pi pi - r). So the nonlinear fit is over theta alone (variable
    projection, Golub and Pereyra 1973): the same minimum as over (theta, l) together, a
    smaller problem at each Levenberg-Marquardt step, and fewer steps to reach the same
    cost (on a real Panda run 0.38 s against 0.5-0.7 s for 400 evaluations, to a lower
    cost).
    """

    def __init__(self, r_pi, r_lin, r_vector):
        u, values, vt = np.linalg.svd(r_lin)
        # numpy's rank rule (matrix_rank): singular values above the largest's rounding.
        tolerance = values[0] * max(r_lin.shape) * np.finfo(float).eps if len(values) else 0.0
        rank = int(np.sum(values > tolerance))
        self._solve = vt[:rank].T / values[:rank]   # l = solve @ (U_k^T (r - R_pi pi))
        self._u_k, rest = u[:, :rank], u[:, rank:]
        self._r_pi, self._r_vector = r_pi, r_vector
        # The data's residual once l is solved: rest^T (R_pi pi - r).
        self.rows = rest.T @ r_pi
        self.target = rest.T @ r_vector

    def solve(self, pi):
        """Return l(pi), the linear unknowns that best fit the data with the bodies' pi."""
        return self._solve @ (self._u_k.T @ (self._r_vector - self._r_pi @ pi))


def fit_bodies(reduced, urdf, start=None):
    """
    Minimise ||R [pi(theta); l] - r||^2 + ||(theta - theta_0) / sigma||^2 over (theta, l).

    reduced: ReducedRows of the columns [bodies' pi (10 nb) | linear terms]; urdf (10 nb,)
    the prior's parameters. start: a previous FitResult whose bodies to begin from (the
    linear terms are solved exactly at every step: LinearTerms).
    """
    nb = len(urdf) // 10
    bodies = [urdf[10 * k:10 * k + 10] for k in range(nb)]
    theta0 = np.concatenate([log_cholesky(b) for b in bodies]) if nb else np.zeros(0)
    width = np.concatenate([prior_width(b) for b in bodies]) if nb else np.zeros(0)
    n_theta = len(theta0)
    r_pi = reduced.r_matrix[:, :n_theta]
    linear = LinearTerms(r_pi, reduced.r_matrix[:, n_theta:], reduced.r_vector)

    def mapped(theta):
        parts = [parameters_of(theta[10 * k:10 * k + 10]) for k in range(nb)]
        pi = np.concatenate([p for p, _ in parts]) if nb else np.zeros(0)
        jac = np.zeros((n_theta, n_theta))
        for k, (_, d) in enumerate(parts):
            jac[10 * k:10 * k + 10, 10 * k:10 * k + 10] = d
        return pi, jac

    def residual(theta):
        # A trial step far out overflows exp(alpha): the step is rejected, not an error.
        with np.errstate(over='ignore', invalid='ignore'):
            pi, _ = mapped(theta)
            out = np.concatenate([linear.rows @ pi - linear.target, (theta - theta0) / width])
        return np.where(np.isfinite(out), out, 1e150)

    prior = np.diag(1.0 / width)

    def jacobian(theta):
        _, d = mapped(theta)
        return np.vstack([linear.rows @ d, prior])

    theta, converged = theta0, True
    if start is not None and nb:
        theta = np.concatenate([log_cholesky(b) for b in np.split(start.parameters, nb)])
    if n_theta:
        solution = least_squares(residual, theta, jac=jacobian, method='lm',
                                 x_scale='jac', xtol=1e-10, ftol=1e-12, gtol=1e-10,
                                 max_nfev=MAX_EVALUATIONS)
        # least_squares' status 0: the evaluations ran out before any tolerance was met.
        theta, converged = solution.x, solution.status > 0
    pi, d = mapped(theta)
    scaled = (r_pi @ d) * width
    information, vectors = np.linalg.eigh(scaled.T @ scaled)
    return FitResult(pi, linear.solve(pi), information, vectors, converged)


def weak_directions(result, names):
    """
    Say, per body, how many of its 10 directions the data leave at the URDF prior.

    The directions are the eigenvectors of the data information in prior units below
    WEAK_INFORMATION; each counts for every body by the share of it that body holds, so a
    body's count is at most 10 and the counts add up to the directions. names: one per body.
    """
    weak = result.vectors[:, result.information < WEAK_INFORMATION]
    counts = np.sum(weak.reshape(len(names), 10, -1)**2, axis=(1, 2)) if weak.size else (
        np.zeros(len(names)))
    return [f'{name}: {count:.0f} of 10 directions not excited by the run (kept at the URDF '
            'value)' for name, count in zip(names, counts) if round(count) >= 1]
