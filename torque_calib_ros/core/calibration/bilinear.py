"""
Readings bilinear in the sensors' compliances and a few shared parameters: a joint fit.

Every sensor i reads z_i,m = C_i . L_i,m(phi) + b_i, with loads affine in shared
parameters phi: L_i,m(phi) = base_i,m + Y_i,m phi (the links' barycentric parameters, or
the gravity vector). For fixed phi each sensor's (C_i, b_i) is eq. 8, a linear least
squares; phi is found by Gauss-Newton on what is left (variable projection), the sensors
eliminated through the Schur complement of the normal equations. The same Schur
complement, split per sensor, is the information the data hold about phi.

Every sum over the samples an iteration needs is a quadratic form in phi of sums formed
once (NormalSums), so the iterations and line searches work on small matrices; only the
recentring and the residuals, when asked for, go over the samples again. The regressor is
read a block of samples at a time, so it need not be held whole (regressor_blocks).
"""
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from torque_calib_ros.core.sensor_model.compliance import RANK_TOLERANCE

MAX_ITERATIONS = 50
# Converged when a step moves phi by less than this many of its prior widths (or scales).
STEP_TOLERANCE = 1e-9
# Relative rounding of a cost formed from the normal sums (of the size of sum w z^2).
COST_ROUNDING = 1e-13
# Steps below this many prior widths (or scales) go on from sums recentred on the samples'
# residuals at that point.
RECENTRE_BELOW = 1e-5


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
    covariance: np.ndarray    # (P, P) of phi: prior and data
    blocks: SensorBlocks
    converged: bool
    sums: object = None       # the NormalSums used: for another solve with the same sigma
    data: tuple = None        # (base, regressor, readings, weights) fitted: for the residuals

    @cached_property
    def residual(self):
        """(M, n) z - prediction, gauge units: a pass over the samples, made when first asked."""
        base, regressor, readings, _ = self.data
        return _residual(base, regressor, readings, self.phi,
                         np.column_stack([self.compliance, self.bias]))

    @cached_property
    def chi_square(self):
        """Sum of (residual / sigma)^2, data only."""
        return float(np.sum(self.data[3] * self.residual**2))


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


# Samples a block when the sums are formed: bounds the temporaries, not the result.
SUM_BLOCK = 4096


def regressor_blocks(regressor):
    """
    Yield (slice, regressor rows): SUM_BLOCK samples at a time, in order.

    regressor: an (M, n, 6, P) array, or anything with .shape and .blocks(size) yielding
    the same (link_inertia.LinksAlong, formed as it is read).
    """
    if isinstance(regressor, np.ndarray):
        for start in range(0, len(regressor), SUM_BLOCK):
            yield slice(start, start + SUM_BLOCK), regressor[start:start + SUM_BLOCK]
    else:
        yield from regressor.blocks(SUM_BLOCK)


class NormalSums:
    """
    The data's weighted normal equations, per sensor, for every phi at once.

    Row k of sensor i's load in sample m is T_k [phi; 1], T_k = (Y_k, base_k) (regressor and
    base rows). With a_m the entries of T_0..T_5 that are not zero in every sample, then 1
    and the reading z, gram = sum_m w a a^T holds every sum the fit needs: for a phi, the
    rows [L; 1; z] are linear in a, so their weighted products are E^T gram E (select()).
    plain[i][k] = sum T_k T_k^T unweighted gives the columns' scales (weighted_sensor_fit's).
    """

    def __init__(self, base, regressor, readings, weights):
        m, n = readings.shape
        self.size = regressor.shape[-1]
        self.count = m
        # Entries zero in every sample add nothing to any sum: left out (the base's kept).
        used = np.zeros((n, 6, self.size + 1), dtype=bool)
        used[..., -1] = True
        for _, rows in regressor_blocks(regressor):
            used[..., :-1] |= (rows != 0.0).any(axis=0)
        self.active = [np.flatnonzero(u.ravel()) for u in used]
        # Position of each active entry as (row k, column c) of T, and each row's entries.
        self.where = [np.divmod(a, self.size + 1) for a in self.active]
        self.row_entries = [[np.flatnonzero(k == row) for row in range(6)]
                            for k, _ in self.where]
        self.gram = [np.zeros((len(a) + 2,) * 2) for a in self.active]
        self.plain = [[np.zeros((len(on),) * 2) for on in rows] for rows in self.row_entries]
        for block, i, a in self._entries(base, regressor, readings):
            for row, on in enumerate(self.row_entries[i]):
                self.plain[i][row] += a[:, on].T @ a[:, on]
            a *= np.sqrt(weights[block, i, None])
            self.gram[i] += a.T @ a   # one operand twice: numpy takes the symmetric product
        self.reference = None

    def _entries(self, base, regressor, readings):
        """Yield (block, sensor i, a (m, d)): each block's rows a = [active entries, 1, z]."""
        for block, rows in regressor_blocks(regressor):
            m = len(rows)
            for i, (k, c) in enumerate(self.where):
                # Gathered from the regressor and base in place: no copy of the whole block.
                on = c < self.size
                a = np.empty((m, len(k) + 2))
                a[:, :-2][:, on] = rows[:, i][:, k[on], c[on]]
                a[:, :-2][:, ~on] = base[block, i][:, k[~on]]
                a[:, -2] = 1.0
                a[:, -1] = readings[block, i]
                yield block, i, a

    def recentre(self, base, regressor, readings, weights, phi, fits):
        """
        Take the residuals r at (phi, the fits' betas) from the samples as the reference.

        Near the optimum the sums' costs and gradient are small differences of large terms
        (sum w z^2 against what the fit explains). With r, sum w a r and sum w r^2 from the
        samples, the ones at a nearby (phi, beta) are r's less a^T dw, dw the change of the
        prediction's coefficients: small terms, their rounding small.
        """
        betas = np.array([f[0] for f in fits])
        residual = np.empty(readings.shape)
        weighted = np.empty(readings.shape)
        # sum w r a: over all entries of T by one product a block, then the active ones;
        # each block's residuals first, from the same regressor rows (one pass).
        full = np.zeros((len(self.active), 6, self.size + 1))
        for block, rows in regressor_blocks(regressor):
            residual[block] = _block_residual(base[block], rows, readings[block], phi, betas)
            weighted[block] = weights[block] * residual[block]
            for i in range(len(self.active)):
                full[i, :, :-1] += np.tensordot(weighted[block, i], rows[:, i], axes=1)
                full[i, :, -1] += weighted[block, i] @ base[block, i]
        moments = []
        for i, active in enumerate(self.active):
            ends = [weighted[:, i].sum(), weighted[:, i] @ readings[:, i]]
            moments.append(np.concatenate([full[i].ravel()[active], ends]))
        self.reference = ([f[3][:, :7] @ f[0] for f in fits], moments,
                          np.sum(weights * residual**2, axis=0))

    def centred(self, i, e, beta, pinv):
        """Return (beta, cost, sum w a r) at (phi, beta) from the reference; beta refined."""
        coefficients, moments, squares = self.reference
        for refine in (True, False):
            dw = e[:, :7] @ beta - coefficients[i]
            gram_dw = self.gram[i] @ dw
            moment = moments[i] - gram_dw
            if refine:
                # One step of iterative refinement: eq. 8's normal equations hold at beta.
                beta = beta + pinv @ (e[:, :7].T @ moment)
        return beta, float(squares[i] - 2.0 * dw @ moments[i] + dw @ gram_dw), moment

    def select(self, i, phi):
        """Return E (d, 8) with a^T E = [L_0..L_5, 1, z] of sensor i at phi."""
        k, c = self.where[i]
        u = np.append(phi, 1.0)
        e = np.zeros((len(k) + 2, 8))
        e[np.arange(len(k)), k] = u[c]
        e[len(k), 6] = e[len(k) + 1, 7] = 1.0
        return e

    def phi_rows(self, i, compliance):
        """Return F (d, P) with a^T F = g^T = (d prediction / d phi) of sensor i, C given."""
        k, c = self.where[i]
        f = np.zeros((len(k) + 2, self.size))
        on = c < self.size
        f[np.flatnonzero(on), c[on]] = compliance[k[on]]
        return f

    def sensor_fit(self, i, phi):
        """Return weighted_sensor_fit from the sums: (beta, pinv, cost, E, sum w a r)."""
        e = self.select(i, phi)
        m8 = e.T @ self.gram[i] @ e
        normal, rhs, zz = m8[:7, :7], m8[:7, 7], m8[7, 7]
        k, c = self.where[i]
        u = np.append(phi, 1.0)
        square = np.zeros(7)
        for row, on in enumerate(self.row_entries[i]):
            v = u[c[on]]
            square[row] = v @ self.plain[i][row] @ v
        square[6] = self.count
        scale = np.sqrt(np.maximum(square, 0.0) / max(self.count, 1))
        scale[scale < 1e-12 * scale.max()] = 1.0
        eig, vectors = np.linalg.eigh(normal / np.outer(scale, scale))
        order = np.argsort(eig)[::-1]
        eig, vectors = eig[order], vectors[:, order]
        s = np.sqrt(np.clip(eig, 0.0, None))
        keep = s > RANK_TOLERANCE * s[0]
        kept = vectors[:, keep]
        beta = (kept @ ((kept.T @ (rhs / scale)) / eig[keep])) / scale
        pinv = (kept / eig[keep]) @ kept.T / np.outer(scale, scale)
        if self.reference is not None:
            beta, cost, moment = self.centred(i, e, beta, pinv)
            return beta, pinv, cost, e, moment
        cost = zz - 2.0 * beta @ rhs + beta @ normal @ beta
        return beta, pinv, cost, e, self.gram[i] @ (e[:, 7] - e[:, :7] @ beta)

    def magnitude(self):
        """Sum of w z^2 (w r^2 once recentred): the size the costs' rounding is relative to."""
        if self.reference is not None:
            return float(np.sum(self.reference[2]))
        return float(sum(g[-1, -1] for g in self.gram))


def _solve_sensors(sums, phi):
    fits = [sums.sensor_fit(i, phi) for i in range(len(sums.gram))]
    return fits, float(sum(f[2] for f in fits))


def _blocks(sums, fits):
    """Return the data information about phi per sensor and the reduced gradient."""
    n, size = len(fits), sums.size
    bias_free = np.zeros((n, size, size))
    free = np.zeros_like(bias_free)
    gradient = np.zeros(size)
    for i, (beta, pinv, _, e, moment) in enumerate(fits):
        gram = sums.gram[i]
        f = sums.phi_rows(i, beta[:6])
        gf = gram @ f
        d = f.T @ gf
        b = e[:, :7].T @ gf                      # (7, P)
        bias_free[i] = d - np.outer(b[6], b[6]) / gram[-2, -2]
        free[i] = d - b.T @ pinv @ b
        # The sensors' own normal equations hold at their optimum, so the reduced gradient
        # is just sum G_i^T W r_i (variable projection).
        gradient += f.T @ moment
    return SensorBlocks(bias_free, free), gradient


def _block_residual(base, rows, readings, phi, betas):
    """Residuals (m, n) of one block: base (m, n, 6) and regressor rows (m, n, 6, P)."""
    loads = base + rows @ phi
    return readings - (np.einsum('mik,ik->mi', loads, betas[:, :6]) + betas[:, 6])


def _residual(base, regressor, readings, phi, betas):
    out = np.empty(readings.shape)
    for block, rows in regressor_blocks(regressor):
        out[block] = _block_residual(base[block], rows, readings[block], phi, betas)
    return out


def solve_bilinear(base, regressor, readings, sigma, phi0, prior_mean=None, prior_info=None,
                   scale=None, sums=None):
    """
    Fit C_i, b_i of every sensor and the shared phi: min sum ((z - C.L(phi) - b)/sigma)^2 + prior.

    base (M, n, 6), regressor (M, n, 6, P), readings and sigma (M, n), phi0 (P,) the start.
    The prior (optional) is Gaussian: mean (P,), information (P, P). `scale` (P,) gives
    phi's natural sizes (the prior widths when there is one) for the convergence test and
    to keep the step well conditioned; directions the data and prior leave undetermined
    are not moved. sums: a previous fit's, with the same data and sigma.
    """
    size = regressor.shape[-1]
    weights = 1.0 / np.square(sigma)
    prior_info = np.zeros((size, size)) if prior_info is None else prior_info
    prior_mean = phi0 if prior_mean is None else prior_mean
    scale = np.ones(size) if scale is None else np.asarray(scale, dtype=float)
    phi = np.array(phi0, dtype=float)
    sums = NormalSums(base, regressor, readings, weights) if sums is None else sums
    sums.reference = None
    # The costs come from the sums, less what the fit explains: rounding of the size of
    # sum w z^2 times eps is all they can resolve, and a step within it is no worse.
    slack = COST_ROUNDING * sums.magnitude()

    def cost(phi, data_cost):
        d = phi - prior_mean
        return float(data_cost + d @ prior_info @ d)

    def recentre(phi, fits):
        sums.recentre(base, regressor, readings, weights, phi, fits)
        fits, data_cost = _solve_sensors(sums, phi)
        return fits, cost(phi, data_cost), COST_ROUNDING * sums.magnitude()

    # The sums' costs and gradient carry rounding of the size of sum w z^2: they lead the
    # iterations until the steps are that small, then the sums are recentred on the
    # samples' residuals there (NormalSums.recentre) for the last steps and the test.
    fits, data_cost = _solve_sensors(sums, phi)
    current = cost(phi, data_cost)
    converged = False
    for _ in range(MAX_ITERATIONS):
        blocks, gradient = _blocks(sums, fits)
        gradient = gradient - prior_info @ (phi - prior_mean)
        schur = blocks.free.sum(axis=0) + prior_info
        step = np.linalg.lstsq(schur * np.outer(scale, scale), gradient * scale,
                               rcond=1e-12)[0] * scale
        length = 1.0
        while length > 1e-4:
            trial = phi + length * step
            trial_fits, trial_data = _solve_sensors(sums, trial)
            trial_cost = cost(trial, trial_data)
            if trial_cost <= current * (1.0 + 1e-12) + slack:
                break
            length /= 2.0
        else:
            if sums.reference is None:
                fits, current, slack = recentre(phi, fits)
                continue
            converged = True   # no decrease along the step: at the minimum to working precision
            break
        phi, fits, current = trial, trial_fits, trial_cost
        moved = np.max(np.abs(length * step / scale))
        if sums.reference is None and moved < RECENTRE_BELOW:
            fits, current, slack = recentre(phi, fits)
        elif moved < STEP_TOLERANCE:
            converged = True
            break
    blocks, _ = _blocks(sums, fits)
    betas = np.array([f[0] for f in fits])
    schur = blocks.free.sum(axis=0) + prior_info
    covariance = np.linalg.pinv(schur * np.outer(scale, scale), rcond=1e-12) * np.outer(
        scale, scale)
    return BilinearFit(phi=phi, compliance=betas[:, :6], bias=betas[:, 6],
                       covariance=covariance, blocks=blocks, converged=converged, sums=sums,
                       data=(base, regressor, readings, weights))
