"""
The links' weight identified with the sensors: barycentric regressor, prior, what the data see.

A body j (a joint's child link, fixed links merged) at pose (R_j, p_j) with mass m_j and
first moment h_j = m_j c_j (c_j its centre of mass in the link frame) loads a sensor i
that carries it with, in base axes and about the sensor origin p_i,

    f = m_j g,    tau = (p_j - p_i) x m_j g + (R_j h_j) x g,

linear in theta_j = (m_j, h_j) and in g. The hanging weight is the same with (M, M c) at
the ee frame. So the readings are bilinear in the compliances and theta
(core.calibration.bilinear); the known weight fixes the scale, unloaded samples the
biases. A Gaussian prior at the URDF values (mass +-20 %, CoM +-20 mm by default) keeps
what the data do not see where the URDF has it; the information matrix says which
directions those are.
"""
from dataclasses import dataclass
from typing import List

import numpy as np

from torque_calib_ros.core.calibration.bilinear import solve_bilinear, weighted_sensor_fit
from torque_calib_ros.core.calibration.regressor_kernels import links_into
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.kinematics_many import BatchLoadModel, BLOCK
from torque_calib_ros.core.model.robot import body_name, cross_rows, rotate_rows
from torque_calib_ros.core.sensor_model.calibration import (DEFAULT_COM_PRIOR, DEFAULT_MASS_PRIOR,
                                                            LinkInertia, LinkInertial,
                                                            WeakDirection)

MODES = ('identify', 'urdf')
# A direction the data inform less than the prior does is "kept at the prior".
WEAK_INFORMATION = 1.0
# Components of a weak direction this large (relative to its largest) are named.
NAMED_COMPONENT = 0.3
# Load points closer than this [m] count as one.
POINT_TOLERANCE = 1e-6
# A sensor's noise column below this fraction of its median is quantisation, not zero noise.
NOISE_FLOOR = 1e-3
# Re-estimations of each sensor's noise from the joint residuals (no noise columns).
NOISE_ROUNDS = 2
PARAMETERS = ('mass', 'CoM x', 'CoM y', 'CoM z')
# Prior information (in prior units) that holds a weak direction at the URDF value.
HOLD_INFORMATION = 1e8


def check_prior(mass_prior, com_prior):
    if not (np.isfinite(mass_prior) and 0.0 < mass_prior <= 1.0):
        raise InputError(f'mass prior must be in (0, 1] (relative one sigma), got {mass_prior}')
    if not (np.isfinite(com_prior) and 0.0 < com_prior <= 0.5):
        raise InputError(f'CoM prior must be in (0, 0.5] m (one sigma), got {com_prior}')


def identified_bodies(load_model):
    """Joint ids whose body some sensor carries and whose URDF mass is not zero."""
    model = load_model.model
    sensors = set(load_model.sensor_joint)
    return [j for j in range(1, model.njoints)
            if sensors & set(model.supports[j]) and model.inertias[j].mass > 0.0]


def _along_regressor(sensor_rot, sensor_pos, body_rot, body_pos, carries, gravity):
    """(N, n, 6, 4): loads per unit (m, h) of one body under gravity g (a vector)."""
    rt = np.swapaxes(sensor_rot, -1, -2)
    g = np.broadcast_to(np.asarray(gravity, dtype=float), body_pos.shape)
    out = np.zeros(sensor_pos.shape[:-1] + (6, 4))
    lever = body_pos[:, None, :] - sensor_pos
    out[..., :3, 0] = rotate_rows(rt, np.broadcast_to(g[:, None], lever.shape))
    out[..., 3:, 0] = rotate_rows(rt, cross_rows(lever, np.broadcast_to(g[:, None],
                                                                        lever.shape)))
    body_columns = np.swapaxes(body_rot, -1, -2)   # row k: R_j e_k
    moment_h = cross_rows(body_columns, np.broadcast_to(g[:, None], body_columns.shape))
    out[..., 3:, 1:] = rt @ np.swapaxes(moment_h, -1, -2)[:, None]
    return out * carries[:, None, None]


def _unit_regressor(sensor_rot, sensor_pos, body_rot, body_pos, carries):
    """(3, N, n, 6, 4): loads per unit (m, h) of one body for gravity e_x, e_y, e_z."""
    return np.stack([_along_regressor(sensor_rot, sensor_pos, body_rot, body_pos, carries, e)
                     for e in np.eye(3)])


def _links_along(sensor_rot, sensor_pos, body_rot, body_pos, carries, gravity, out):
    """
    Write into out (N, n, 6, 4 B) _along_regressor of every body at once, for one gravity.

    body_rot (N, B, 3, 3), body_pos (N, B, 3), carries (B, n). The moment of body b about
    sensor i is R_i^T ((p_b - p_i) x g) for its mass and R_i^T ((R_b e_k) x g) for h_k: the
    body terms are formed once and rotated into every sensor's axes together. The readable
    form: regressor_kernels.links_into, which the fit uses, gives the same bits.
    """
    m, n = sensor_pos.shape[:2]
    bodies = body_pos.shape[1]
    g = np.asarray(gravity, dtype=float)
    terms = np.empty((m, 3, bodies, 4))
    terms[:, :, :, 0] = np.swapaxes(cross_rows(body_pos, g), 1, 2)
    for k in range(3):
        terms[:, :, :, 1 + k] = np.swapaxes(cross_rows(body_rot[..., k], g), 1, 2)
    terms = terms.reshape(m, 3, 4 * bodies)
    out[:, :, :3] = 0.0
    rt = np.swapaxes(sensor_rot, -1, -2)
    out[:, :, 3:] = rt @ terms[:, None]
    out[:, :, 3:, 0::4] -= rotate_rows(rt, cross_rows(sensor_pos, g))[..., None]
    out[:, :, :3, 0::4] = rotate_rows(rt, g)[..., None]
    out *= np.repeat(carries.T, 4, axis=1)[None, :, None, :]


@dataclass
class GravityRegressor:
    """
    Loads of every sample as linear functions of the gravity vector and of theta.

    Holds the frames (sensors, bodies, ee) of every sample; the regressors along a gravity
    vector are formed from them when asked, a block of samples at a time if wanted.
    """

    bodies: List[int]
    carries: np.ndarray      # (B, n): 1 where sensor i carries body b
    sensor_rot: np.ndarray   # (M, n, 3, 3) and (M, n, 3)
    sensor_pos: np.ndarray
    body_rot: np.ndarray     # (M, B, 3, 3) and (M, B, 3)
    body_pos: np.ndarray
    ee_rot: np.ndarray       # (M, 3, 3) and (M, 3)
    ee_pos: np.ndarray
    external: np.ndarray     # (M, 4): the recorded hanging weight (M, M c)

    @classmethod
    def build(cls, load_model, samples, bodies, kin=None):
        """
        Place the samples' frames, or take them from kin when given.

        kin: the samples' KinematicsMany (still, BatchLoadModel.evaluate) under a load
        model of the same robot and layout: frames do not depend on the inertials.
        """
        model = load_model.model
        carries = np.array([[sj in model.supports[j] for sj in load_model.sensor_joint]
                            for j in bodies], dtype=float).reshape(len(bodies), -1)
        external = np.hstack([samples.load_kg[:, None],
                              samples.load_kg[:, None] * samples.load_com])
        if kin is None:
            kin = BatchLoadModel(load_model).evaluate(samples.positions)
        return cls(list(bodies), carries, kin.sensor_rotation, kin.sensor_position,
                   kin.joint_rotation[:, bodies], kin.joint_position[:, bodies],
                   kin.ee_rotation, kin.ee_position, external)

    def __len__(self):
        return len(self.external)

    def links_along(self, gravity, block=slice(None)):
        """(m, n, 6, 4 B): d load / d theta of the samples in `block` under `gravity`."""
        index = np.arange(len(self))[block]
        out = np.empty((len(index),) + self.sensor_pos.shape[1:2] + (6, 4 * len(self.bodies)))
        self.links_along_into(index, gravity, out)
        return out

    def links_along_into(self, index, gravity, out):
        """Write links_along of the samples `index` (indices or a slice) into `out`."""
        links_into(self.sensor_rot[index], self.sensor_pos[index], self.body_rot[index],
                   self.body_pos[index], self.carries, np.asarray(gravity, dtype=float), out)

    def weight_along(self, gravity, block=slice(None)):
        """(m, n, 6, 4): d load / d (M, M c) of the hanging weight at the ee frame."""
        return _along_regressor(self.sensor_rot[block], self.sensor_pos[block],
                                self.ee_rot[block], self.ee_pos[block],
                                np.ones(self.sensor_pos.shape[1]), gravity)

    @property
    def links(self):
        """(3, M, n, 6, 4 B): per gravity axis, d load / d theta (large: for checks)."""
        return np.stack([self.links_along(e) for e in np.eye(3)])

    @property
    def weight(self):
        """(3, M, n, 6, 4): per gravity axis, d load / d (M, M c) at the ee."""
        return np.stack([self.weight_along(e) for e in np.eye(3)])

    def external_loads(self, gravity):
        out = np.empty(self.sensor_pos.shape[:2] + (6,))
        for start in range(0, len(self), BLOCK):
            block = slice(start, start + BLOCK)
            out[block] = np.einsum('mikp,mp->mik', self.weight_along(gravity, block),
                                   self.external[block])
        return out

    def loads(self, theta, gravity):
        out = self.external_loads(gravity)
        for start in range(0, len(self), BLOCK):
            block = slice(start, start + BLOCK)
            out[block] += self.links_along(gravity, block) @ theta
        return out


class LinksAlong:
    """
    GravityRegressor.links_along(gravity) of all samples, formed a block at a time as read.

    Whole it is large (0.9 GB at 100 000 samples of the 6-joint arm) and the joint fit
    reads it a block at a time (bilinear.regressor_blocks), so it is formed again each
    time instead of kept: one block's worth of memory.
    """

    def __init__(self, regressor, gravity):
        """Take the samples' frames (a GravityRegressor) and the gravity vector."""
        self.regressor, self.gravity = regressor, np.asarray(gravity, dtype=float)
        self.shape = (len(regressor), regressor.sensor_pos.shape[1], 6,
                      4 * len(regressor.bodies))

    def blocks(self, size):
        """Yield (slice, rows (m, n, 6, P)) in order; the rows are overwritten by the next."""
        count = self.shape[0]
        buffer = np.empty((min(size, count),) + self.shape[1:])
        for start in range(0, count, size):
            block = slice(start, min(start + size, count))
            rows = buffer[:block.stop - start]
            self.regressor.links_along_into(block, self.gravity, rows)
            yield block, rows


def urdf_theta(model, bodies):
    inertias = [model.inertias[j] for j in bodies]
    return np.concatenate([[i.mass, *(i.mass * np.asarray(i.lever))] for i in inertias])


def prior_factor(model, bodies, mass_prior, com_prior):
    """L with prior covariance L L^T of theta; L's columns are (mass, CoM x, y, z) widths."""
    size = 4 * len(bodies)
    factor = np.zeros((size, size))
    for b, j in enumerate(bodies):
        mass, com = model.inertias[j].mass, np.asarray(model.inertias[j].lever)
        jac = np.zeros((4, 4))   # d(m, m c) / d(m, c)
        jac[0, 0] = 1.0
        jac[1:, 0] = com
        jac[1:, 1:] = mass * np.eye(3)
        factor[4 * b:4 * b + 4, 4 * b:4 * b + 4] = jac @ np.diag(
            [mass_prior * mass, com_prior, com_prior, com_prior])
    return factor


def identification_gap(samples):
    """None when the samples can identify the links' weight, else what they lack."""
    loaded = samples.load_kg > 0
    points = np.unique(np.round(samples.load_com[loaded] / POINT_TOLERANCE), axis=0)
    lacks = []
    if not np.any(~loaded):
        lacks.append('no unloaded samples')
    if len(points) < 2:
        lacks.append(f'the weight at {len(points)} point{"s" * (len(points) != 1)}')
    if not lacks:
        return None
    return (f'from the URDF: identifying them needs unloaded samples and the '
            f'weight at two or more points (these samples have {" and ".join(lacks)})')


def floored_noise(noise, readings):
    """
    Noise columns with zeros lifted: a quantised gauge can sit still for a whole window.

    The floor is NOISE_FLOOR of the sensor's median noise, and never below a billionth of
    the spread of its readings.
    """
    floor = np.maximum(NOISE_FLOOR * np.median(noise, axis=0),
                       1e-9 * np.std(readings, axis=0) + 1e-300)
    return np.maximum(noise, floor[None, :])


def sensor_noise(load_model, regressor, theta, samples, noise):
    """(M, n) one sigma per reading: the noise columns, or each sensor's fit residual."""
    if noise is not None:
        return floored_noise(noise, samples.readings)
    loads = regressor.loads(theta, load_model.robot.gravity)
    return residual_noise(loads, samples.readings)


def residual_noise(loads, readings):
    sigma = np.zeros(readings.shape)
    ones = np.ones(len(readings))
    for i in range(readings.shape[1]):
        beta, _ = weighted_sensor_fit(loads[:, i], readings[:, i], ones)
        sigma[:, i] = rms_sigma(readings[:, i] - loads[:, i] @ beta[:6] - beta[6])
    return sigma


def rms_sigma(residual, parameters=7):
    """Noise estimate from a residual, corrected for the fitted parameters."""
    dof = max(len(residual) - parameters, 1)
    return max(float(np.sqrt(residual @ residual / dof)), 1e-300)


def _named(components):
    """Group (link, parameter) pairs per link: 'a mass, CoM y', 'b CoM z'."""
    links = {}
    for link, parameter in components:
        links.setdefault(link, []).append(parameter)
    return [f'{link} {", ".join(parameters)}' for link, parameters in links.items()]


def weak_directions(fit, factor, names, sensor_names):
    """
    Directions (in prior units) the data inform less than the prior; traded or harmless.

    Directions of one kind (harmless, or traded against the same sensors) are reported
    together. names: (link, parameter) per column of theta.
    """
    def information(blocks):
        return factor.T @ blocks @ factor

    eig, vectors = np.linalg.eigh(information(fit.blocks.free.sum(axis=0)))
    kinds = {}
    for value, v in zip(eig, vectors.T):
        if value >= WEAK_INFORMATION:
            continue
        seen = [float(v @ information(b) @ v) for b in fit.blocks.bias_free]
        lost = [s - float(v @ information(b) @ v) for s, b in zip(seen, fit.blocks.free)]
        traded = tuple(sensor_names[i] for i in np.argsort(lost)[::-1]
                       if lost[i] >= WEAK_INFORMATION) if sum(seen) >= WEAK_INFORMATION else ()
        big = np.flatnonzero(np.abs(v) >= NAMED_COMPONENT * np.abs(v).max())
        components, least = kinds.get(traded, (set(), np.inf))
        kinds[traded] = (components | set(big.tolist()), min(least, max(float(value), 0.0)))
    return [WeakDirection(_named([names[k] for k in sorted(components)]), least, list(traded))
            for traded, (components, least) in kinds.items()]


def _link_results(model, bodies, theta, covariance):
    links = []
    for b, j in enumerate(bodies):
        mass, h = theta[4 * b], theta[4 * b + 1:4 * b + 4]
        com = h / mass
        jac = np.zeros((4, 4))   # d(m, c) / d(m, h)
        jac[0, 0] = 1.0
        jac[1:, 0] = -com / mass
        jac[1:, 1:] = np.eye(3) / mass
        cov = jac @ covariance[4 * b:4 * b + 4, 4 * b:4 * b + 4] @ jac.T
        std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        inertia = model.inertias[j]
        links.append(LinkInertial(link=body_name(model, j), joint=model.names[j],
                                  urdf_mass=float(inertia.mass),
                                  urdf_com=np.array(inertia.lever, dtype=float),
                                  mass=float(mass), com=com, mass_std=float(std[0]),
                                  com_std=std[1:]))
    return links


def identify_link_inertia(load_model, samples, noise=None, mode='identify',
                          mass_prior=DEFAULT_MASS_PRIOR, com_prior=DEFAULT_COM_PRIOR, kin=None):
    """
    Identify the mass and CoM of every body a sensor carries, or say why the URDF's are kept.

    noise: (M, n) one sigma of each reading (the s:<sensor> columns), or None to estimate
    each sensor's from its residuals. kin: the samples' kinematics, if evaluated already
    (GravityRegressor.build).
    """
    if mode not in MODES:
        raise InputError(f'link inertia must be identify or urdf, got {mode!r}')
    check_prior(mass_prior, com_prior)
    result = LinkInertia('urdf', mass_prior=mass_prior, com_prior=com_prior)
    if not load_model.link_gravity:
        result.note = 'not modelled (link gravity off)'
        return result
    if mode == 'urdf':
        result.note = 'from the URDF (link inertia mode urdf)'
        return result
    gap = identification_gap(samples)
    bodies = identified_bodies(load_model)
    if gap is not None or not bodies:
        result.note = gap or 'from the URDF: no sensor carries a link with mass in the URDF'
        return result
    model = load_model.model
    regressor = GravityRegressor.build(load_model, samples, bodies, kin)
    fit, factor = fit_links(load_model, regressor, samples, noise, mass_prior, com_prior)
    masses = fit.phi[0::4]
    if not fit.converged or np.any(masses <= 0.0):
        result.note = ('from the URDF: the joint fit did not reach physical '
                       'values (a mass <= 0 or no convergence); check the load records')
        return result
    names = [(body_name(model, j), p) for j in bodies for p in PARAMETERS]
    result.source = 'identified'
    result.note = (f'identified from {len(samples)} samples with a prior at the URDF values '
                   f'(mass +-{100 * mass_prior:.0f} %, CoM +-{1000 * com_prior:.0f} mm)')
    result.links = _link_results(model, bodies, fit.phi, fit.covariance)
    result.weak = weak_directions(fit, factor, names, load_model.sensor_names)
    return result


def fit_links(load_model, regressor, samples, noise, mass_prior, com_prior, gravity=None):
    """
    Fit compliances, biases and link parameters jointly: (BilinearFit, prior factor).

    Directions the data inform less than the prior are then held at the URDF values
    exactly, the rest refitted: there the data would only move the links by noise, and a
    traded direction moves a sensor's frame with them.
    """
    model = load_model.model
    gravity = load_model.robot.gravity if gravity is None else gravity
    theta0 = urdf_theta(model, regressor.bodies)
    factor = prior_factor(model, regressor.bodies, mass_prior, com_prior)
    inverse = np.linalg.inv(factor)
    prior_info = inverse.T @ inverse
    scale = np.sqrt(np.diag(factor @ factor.T))
    base = regressor.external_loads(gravity)
    links = LinksAlong(regressor, gravity)
    sigma = sensor_noise(load_model, regressor, theta0, samples, noise)

    def solve(sigma, start, info, sums=None):
        return solve_bilinear(base, links, samples.readings, sigma, start, theta0, info, scale,
                              sums)

    fit = solve(sigma, theta0, prior_info)
    for _ in range(0 if noise is not None else NOISE_ROUNDS):
        # The first fit's residuals are closer to the noise than the URDF model's were.
        sigma = np.repeat([[rms_sigma(r) for r in fit.residual.T]], len(samples), axis=0)
        fit = solve(sigma, fit.phi, prior_info)
    eig, vectors = np.linalg.eigh(factor.T @ fit.blocks.free.sum(axis=0) @ factor)
    weak = vectors[:, eig < WEAK_INFORMATION]
    if weak.shape[1]:
        held = inverse.T @ weak
        fit = solve(sigma, fit.phi, prior_info + HOLD_INFORMATION * held @ held.T, fit.sums)
    return fit, factor
