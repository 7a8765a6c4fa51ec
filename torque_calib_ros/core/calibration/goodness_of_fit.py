"""
Does the model explain the calibration data, or only the noise's share of them? If not, why.

With each reading's noise known (the journal's s:<sensor> columns), the weighted residual
sum of squares follows chi-square with (readings - parameters) degrees of freedom while
the model is right. Without them a stated heuristic stands in: samples taken at the same
pose (a routine that revisits its poses under each load) differ only by noise and by what
the load explains, so the spread of the residuals within a pose estimates the noise. With
neither, the noise is at most what the model with the gravity direction free leaves: the
one alternative that always applies, and the usual mistake (a tilted mount given no
gravity vector). Residuals well above that bound are a mismatch whatever the noise;
within it they prove nothing, and the fit says it cannot tell.

A model mismatch is then traced to its likely causes by how much of the excess misfit
(chi-square minus its degrees of freedom) each alternative explains, net of the parameters
it adds: the gravity vector refitted (direction free), the link inertials identified (or,
when they were, with a five times wider prior), a free load per sample (wrong load
records), one sensor left out (its layout entry).
"""
from dataclasses import dataclass, field
from typing import List

import numpy as np

from torque_calib_ros.core.calibration.bilinear import solve_bilinear, weighted_sensor_fit
from torque_calib_ros.core.calibration.link_inertia import (fit_links, floored_noise,
                                                            GravityRegressor, identified_bodies,
                                                            rms_sigma, urdf_theta)

# Residuals this many times what the noise explains, and (chi-square test) at least this
# many standard deviations of the statistic above its mean, are a model mismatch.
MISMATCH_RATIO = 2.0
MISMATCH_Z = 5.0
# Joint positions within this [rad or m] are the same pose.
SAME_POSE = 1e-3
WIDER_PRIOR = 5.0
WORST_SAMPLES = 3
CAUSES = ('gravity vector', 'URDF inertials', 'load records', 'sensor layout')
TESTS = {'chi_square': 'chi-square test against the noise columns',
         'repeated_poses': 'heuristic: noise from the spread of residuals at repeated poses',
         'gravity_bound': 'heuristic: without noise columns or repeated poses, noise taken as '
                          'at most what the fit with the gravity direction free leaves'}


@dataclass
class Cause:
    name: str
    explained: float   # share of the excess misfit this alternative removes, net
    advice: str


@dataclass
class GoodnessOfFit:
    test: str          # 'chi_square', 'repeated_poses', 'gravity_bound' or 'none'
    ratio: float       # RMS of the residuals over what the noise explains (1 = noise)
    chi_square: float
    dof: int
    mismatch: bool
    causes: List[Cause] = field(default_factory=list)

    def text(self):
        if self.test == 'none':
            return ('not tested: without noise columns (s:<sensor>) or repeated poses the fit '
                    'cannot tell misfit from noise')
        how = TESTS[self.test]
        head = (f'residuals {self.ratio:.3g}x what the noise explains ({how}; chi-square '
                f'{self.chi_square:.4g} for {self.dof} degrees of freedom)')
        if not self.mismatch:
            return f'the model explains the data: {head}'
        ranked = '; '.join(f'{k}. {c.name}: {c.advice}' for k, c in enumerate(self.causes, 1))
        return (f'the model does not explain the data: {head}. Likely causes, most likely '
                f'first: {ranked}')

    def document(self):
        return {'test': self.test, 'ratio': float(self.ratio),
                'chi_square': float(self.chi_square), 'dof': int(self.dof),
                'mismatch': bool(self.mismatch), 'summary': self.text(),
                'causes': [{'cause': c.name, 'explained': float(c.explained),
                            'advice': c.advice} for c in self.causes]}


def _free_residuals(loads, readings, weights):
    out, betas = np.zeros(readings.shape), []
    for i in range(readings.shape[1]):
        beta, _ = weighted_sensor_fit(loads[:, i], readings[:, i], weights[:, i])
        out[:, i] = readings[:, i] - loads[:, i] @ beta[:6] - beta[6]
        betas.append(beta)
    return out, np.array(betas)


def repeated_pose_noise(positions, residual):
    """(n,) noise per sensor from the spread of residuals within repeated poses, or None."""
    keys = np.round(positions / SAME_POSE).astype(np.int64)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    group = group.ravel()
    counts = np.bincount(group)
    if np.sum(counts - 1) < 2 * residual.shape[1]:
        return None
    means = np.stack([np.bincount(group, weights=r) / counts for r in residual.T], axis=1)
    spread = np.sum((residual - means[group])**2, axis=0) / np.sum(counts - 1)
    return np.sqrt(np.maximum(spread, 1e-300))


def _wilson_hilferty(chi_square, dof):
    """Return the standard score of a chi-square statistic (cube-root normal approximation)."""
    k = max(dof, 1)
    return ((chi_square / k)**(1 / 3) - (1 - 2 / (9 * k))) / np.sqrt(2 / (9 * k))


def goodness_of_fit(load_model, loads, samples, cal, inertia):
    """Test the fit against the noise and, on a mismatch, rank the likely causes."""
    readings = samples.readings
    m, n = readings.shape
    linked = len(inertia.identified_links or [])
    dof = m * n - sum(s.rank for s in cal.sensors) - 4 * linked
    gravity = GravityLoads(load_model, samples)
    if samples.noise is not None:
        test, sigma = 'chi_square', floored_noise(samples.noise, readings)
    else:
        residual, _ = _free_residuals(loads, readings, np.ones(readings.shape))
        test, per_sensor = 'repeated_poses', repeated_pose_noise(samples.positions, residual)
        if per_sensor is None:
            test, per_sensor = 'gravity_bound', gravity_bound_noise(gravity, residual)
        sigma = np.broadcast_to(per_sensor, readings.shape)
    weights = 1.0 / sigma**2
    residual, betas = _free_residuals(loads, readings, weights)
    chi_square = float(np.sum(weights * residual**2))
    ratio = float(np.sqrt(chi_square / max(dof, 1)))
    mismatch = ratio > MISMATCH_RATIO and (
        test != 'chi_square' or _wilson_hilferty(chi_square, dof) > MISMATCH_Z)
    if test == 'gravity_bound' and not mismatch:
        # Within the bound the noise may be all the residuals are, or a small part: no verdict.
        return GoodnessOfFit('none', float('nan'), float('nan'), dof, False)
    result = GoodnessOfFit(test, ratio, chi_square, dof, mismatch)
    if mismatch:
        result.causes = rank_causes(load_model, gravity, samples, sigma, residual, betas,
                                    chi_square, dof, inertia, cal)
    return result


class GravityLoads:
    """
    The samples' loads as linear functions of the gravity vector, formed when first asked.

    One set per set of link inertials to try: the load model's and, when those were
    identified, the URDF's too. Identified under a wrong gravity vector the inertials
    absorb part of its error, and with them the refitted gravity explains less of it.
    """

    def __init__(self, load_model, samples):
        """Keep what the loads need; the regressor is built only when a fit asks for it."""
        self.load_model, self.samples = load_model, samples
        self.bodies = identified_bodies(load_model)
        self.thetas = [np.zeros(4 * len(self.bodies))]
        if load_model.link_gravity and self.bodies:
            self.thetas = [urdf_theta(load_model.model, self.bodies)]
            urdf = urdf_theta(load_model.robot.model, self.bodies)
            if not np.array_equal(urdf, self.thetas[0]):
                self.thetas.append(urdf)
        self._regressor, self._per_axis = None, {}

    @property
    def regressor(self):
        """Return the links' GravityRegressor of the samples (built on first use)."""
        if self._regressor is None:
            self._regressor = GravityRegressor.build(self.load_model, self.samples,
                                                     self.bodies)
        return self._regressor

    def per_axis(self, k):
        """(M, n, 6, 3): d load / d g, the links' weight at inertials thetas[k] included."""
        if k not in self._per_axis:
            self._per_axis[k] = np.stack([self.regressor.loads(self.thetas[k], e)
                                          for e in np.eye(3)], axis=-1)
        return self._per_axis[k]


def gravity_bound_noise(gravity, residual):
    """
    (n,) upper bound of each sensor's noise: its residual RMS with the gravity direction free.

    gravity: the samples' GravityLoads. residual: the given model's unweighted residuals
    (M, n), whose RMS weights the sensors in that fit (their gauge units differ by orders of
    magnitude).
    """
    given = np.array([rms_sigma(r) for r in residual.T])
    fit, _ = refit_gravity(gravity, np.broadcast_to(given, residual.shape))
    return np.array([rms_sigma(r) for r in fit.residual.T])


def refit_gravity(gravity, sigma):
    """
    Fit every sensor with the gravity direction free: (BilinearFit, g of the given size).

    gravity: the samples' GravityLoads; the best fit over its sets of inertials is kept.
    The readings are bilinear in (C_i, g), and Gauss-Newton from the g given can stop in a
    local minimum (a mount tilted 20 deg about base y, fitted upright: 23 deg off). Relaxed
    to W_i = C_i g^T free per sensor the fit is linear, and the g the W_i share is a start
    near the global minimum (_relaxed_gravity); the better of the two starts is kept.
    """
    g0 = np.asarray(gravity.load_model.robot.gravity, dtype=float)
    size = np.linalg.norm(g0)
    readings = gravity.samples.readings
    fits = []
    for k in range(len(gravity.thetas)):
        per_axis, sums = gravity.per_axis(k), None
        base = np.zeros(per_axis.shape[:-1])
        for start in (g0, _relaxed_gravity(per_axis, readings, sigma, g0)):
            fits.append(solve_bilinear(base, per_axis, readings, sigma, start,
                                       scale=np.full(3, size), sums=sums))
            sums = fits[-1].sums
    fit = min(fits, key=lambda f: f.chi_square)
    # Gravity's size trades against every compliance, and its sign with theirs: the data
    # fix a direction up to sign; of the two, the one nearer the g given.
    g = fit.phi * size / np.linalg.norm(fit.phi)
    return fit, (g if g @ g0 >= 0.0 else -g)


def _relaxed_gravity(per_axis, readings, sigma, g0):
    """Return the gravity vector (size and side of g0) shared by the linear fits' C_i g^T."""
    m, n = readings.shape
    votes = []
    for i in range(n):
        beta, _ = weighted_sensor_fit(per_axis[:, i].reshape(m, 18), readings[:, i],
                                      1.0 / np.square(sigma[:, i]))
        # In noise units, so that each sensor's say is what its data hold.
        votes.append(beta[:18].reshape(6, 3) / np.sqrt(np.mean(np.square(sigma[:, i]))))
    direction = np.linalg.svd(np.concatenate(votes), full_matrices=False)[2][0]
    return direction * np.linalg.norm(g0) * (1.0 if direction @ g0 >= 0.0 else -1.0)


def rank_causes(load_model, gravity, samples, sigma, residual, betas, chi_square, dof, inertia,
                cal):
    """
    Rank the four usual causes of a mismatch, most explaining first (ties: CAUSES order).

    gravity: the samples' GravityLoads under load_model.
    """
    excess = max(chi_square - dof, 1e-300)
    regressor = gravity.regressor
    causes = [_gravity_cause(load_model, gravity, sigma, chi_square, excess),
              _inertia_cause(load_model, regressor, samples, sigma, chi_square, excess,
                             inertia),
              _load_record_cause(load_model, regressor, residual, betas, sigma, excess),
              _layout_cause(residual, sigma, cal, len(samples), excess)]
    order = sorted(range(len(causes)), key=lambda k: (-round(causes[k].explained, 2), k))
    return [causes[k] for k in order]


def _share(reduction, parameters, excess):
    return float(np.clip((reduction - parameters) / excess, 0.0, 1.0))


def _gravity_cause(load_model, gravity, sigma, chi_square, excess):
    g0 = np.asarray(load_model.robot.gravity, dtype=float)
    fit, g = refit_gravity(gravity, sigma)
    share = _share(chi_square - fit.chi_square, 2, excess)
    angle = np.degrees(np.arccos(np.clip(g @ g0 / (g0 @ g0), -1.0, 1.0)))
    vector = ','.join(f'{v:.6g}' for v in g)
    return Cause(CAUSES[0], share, f'gravity {vector} m/s^2 ({angle:.1f} deg from the one '
                 f'given) explains {100 * share:.0f} % of the misfit; check the mount and give '
                 'the gravity vector in base coordinates (--gravity, or the gravity parameter)')


def _inertia_cause(load_model, regressor, samples, sigma, chi_square, excess, inertia):
    if not regressor.bodies:
        return Cause(CAUSES[1], 0.0, 'no sensor carries a link with a URDF mass')
    widen = WIDER_PRIOR if inertia.source == 'identified' else 1.0
    fit, _ = fit_links(load_model, regressor, samples, sigma, widen * inertia.mass_prior,
                       min(widen * inertia.com_prior, 0.5))
    share = _share(chi_square - fit.chi_square, 4 * len(regressor.bodies), excess)
    if not load_model.link_gravity:
        advice = (f"modelling the links' weight explains {100 * share:.0f} % of the misfit; "
                  'drop --no-link-gravity (the link_gravity setting)')
    elif inertia.source == 'identified':
        advice = (f'identified with a {WIDER_PRIOR:g}x wider prior they explain '
                  f'{100 * share:.0f} % of the misfit; widen the prior (--mass-prior, '
                  '--com-prior) if the URDF is far off')
    else:
        advice = (f'identifying the link masses and CoMs explains {100 * share:.0f} % of the '
                  f'misfit ({inertia.note}); collect what that needs and use '
                  '--link-inertia identify')
    return Cause(CAUSES[1], share, advice)


def _load_record_cause(load_model, regressor, residual, betas, sigma, excess):
    m, n = residual.shape
    if n <= 4:
        return Cause(CAUSES[2], 0.0, 'too few sensors to test the load records')
    weight = regressor.weight_along(load_model.robot.gravity)   # (M, n, 6, 4)
    jac = np.einsum('mikp,ik->mip', weight, betas[:, :6]) / sigma[..., None]
    scaled = residual / sigma
    reductions = np.zeros(m)
    for s in range(m):
        fitted = np.linalg.lstsq(jac[s], scaled[s], rcond=1e-10)[0]
        reductions[s] = float(np.sum((jac[s] @ fitted)**2))
    share = _share(reductions.sum(), 4 * m, excess)
    worst = ', '.join(str(k + 1) for k in np.argsort(reductions)[::-1][:WORST_SAMPLES])
    return Cause(CAUSES[2], share, f'a free load per sample explains {100 * share:.0f} % of the '
                 f'misfit, most in samples {worst} (from 1, file order); check the recorded '
                 'load_kg and load_com of those')


def _layout_cause(residual, sigma, cal, samples, excess):
    per_sensor = np.sum((residual / sigma)**2, axis=0)
    dof = np.array([samples - s.rank for s in cal.sensors])
    worst = int(np.argmax(per_sensor - dof))
    share = _share(per_sensor[worst], dof[worst], excess)
    name = cal.sensors[worst].spec.name
    return Cause(CAUSES[3], share, f'sensor {name} alone carries {100 * share:.0f} % of the '
                 'misfit; check its joint or link, xyz and rpy in the sensor layout, and its '
                 'place in the gauge order')


def blame_mismatch(cal, fitness):
    """On a mismatch, say so in each unidentifiable sensor's reason instead of blaming it."""
    if not fitness.mismatch:
        return
    first = fitness.causes[0].name
    for s in cal.sensors:
        if not s.identifiable:
            s.reason = (f'not judged: the model does not explain the data (most likely the '
                        f'{first}; see goodness_of_fit), so this is no verdict on the sensor '
                        f'(with the model as given: {s.reason})')
