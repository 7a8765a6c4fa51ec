"""
The links' weight identified with the sensors: barycentric regressor, prior, what the data see.

A body j (a joint's child link, fixed links merged) at pose (R_j, p_j) with mass m_j and
first moment h_j = m_j c_j (c_j its centre of mass in the link frame) loads a sensor i
that carries it with, in base axes and about the sensor origin p_i,

    f = m_j g,    tau = (p_j - p_i) x m_j g + (R_j h_j) x g,

linear in theta_j = (m_j, h_j) and in g. The hanging weight is the same with (M, M c) at
the ee frame. So the readings are bilinear in the compliances and theta (core.bilinear);
the known weight fixes the scale, unloaded samples the biases. A Gaussian prior at the URDF
values (mass +-20 %, CoM +-20 mm by default) keeps what the data do not see where the
URDF has it; the information matrix says which directions those are.
"""
from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np
import pinocchio as pin

from torque_calib_ros.core.bilinear import solve_bilinear, weighted_sensor_fit
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.kinematics_many import BatchLoadModel, BLOCK
from torque_calib_ros.core.robot import cross_rows, rotate_rows

MODES = ('identify', 'urdf')
DEFAULT_MASS_PRIOR = 0.20   # one sigma, relative to the URDF mass
DEFAULT_COM_PRIOR = 0.020   # one sigma [m], per axis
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


@dataclass
class LinkInertial:
    link: str
    joint: str
    urdf_mass: float
    urdf_com: np.ndarray      # (3,) in the link frame [m]
    mass: float               # identified
    com: np.ndarray
    mass_std: float
    com_std: np.ndarray


@dataclass
class WeakDirection:
    """A combination of link parameters the data do not determine (kept at the prior)."""

    components: List[str]     # per link, e.g. 'wrist_3_link mass, CoM y'
    information: float        # data information in prior units (< WEAK_INFORMATION)
    traded_with: List[str]    # sensors whose compliance it trades against; [] = harmless

    def text(self):
        what = ', '.join(self.components)
        if not self.traded_with:
            return (f'{what}: no reading depends on it beyond what the biases absorb '
                    '(kept at the URDF value, harmless)')
        return (f'{what}: trades against the compliance of {", ".join(self.traded_with)} '
                '(kept at the URDF prior); hang the weight at a third point off the line '
                'of the other two, or tighten the prior')


@dataclass
class LinkInertia:
    """What the calibration used for the links' weight, and why."""

    source: str                                   # 'identified' or 'urdf'
    note: Optional[str] = None
    mass_prior: float = DEFAULT_MASS_PRIOR
    com_prior: float = DEFAULT_COM_PRIOR
    links: List[LinkInertial] = field(default_factory=list)
    weak: List[WeakDirection] = field(default_factory=list)

    @property
    def identified_links(self):
        return self.links if self.source == 'identified' else None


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


def _child_link(model, jid):
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == jid and np.allclose(
                f.placement.homogeneous, np.eye(4)):
            return f.name
    return model.names[jid]


def _unit_regressor(sensor_rot, sensor_pos, body_rot, body_pos, carries):
    """(3, N, n, 6, 4): loads per unit (m, h) of one body for gravity e_x, e_y, e_z."""
    rt = np.swapaxes(sensor_rot, -1, -2)
    out = np.zeros((3,) + sensor_pos.shape[:-1] + (6, 4))
    lever = body_pos[:, None, :] - sensor_pos
    body_columns = np.swapaxes(body_rot, -1, -2)   # row k: R_j e_k
    for a in range(3):
        g = np.zeros(3)
        g[a] = 1.0
        moment_m = cross_rows(lever, np.broadcast_to(g, lever.shape))
        out[a, ..., :3, 0] = rt[..., a]
        out[a, ..., 3:, 0] = rotate_rows(rt, moment_m)
        moment_h = cross_rows(body_columns, np.broadcast_to(g, body_columns.shape))
        out[a, ..., 3:, 1:] = rt @ np.swapaxes(moment_h, -1, -2)[:, None]
    return out * carries[:, None, None]


@dataclass
class GravityRegressor:
    """Loads of every sample as linear functions of the gravity vector and of theta."""

    bodies: List[int]
    links: np.ndarray      # (3, M, n, 6, 4 B): per gravity axis, d load / d theta
    weight: np.ndarray     # (3, M, n, 6, 4): per gravity axis, d load / d (M, M c) at the ee
    external: np.ndarray   # (M, 4): the recorded hanging weight (M, M c)

    @classmethod
    def build(cls, load_model, samples, bodies):
        model = load_model.model
        carries = np.array([[sj in model.supports[j] for sj in load_model.sensor_joint]
                            for j in bodies], dtype=float)
        m, n = len(samples), len(load_model.sensor_joint)
        links = np.zeros((3, m, n, 6, 4 * len(bodies)))
        weight = np.zeros((3, m, n, 6, 4))
        batch = BatchLoadModel(load_model)
        for start in range(0, m, BLOCK):
            block = slice(start, start + BLOCK)
            kin = batch.evaluate(samples.positions[block])
            world = batch.world_placements(samples.positions[block])
            rot, pos = kin.sensor_rotation, kin.sensor_position
            for b, j in enumerate(bodies):
                links[:, block, :, :, 4 * b:4 * b + 4] = _unit_regressor(
                    rot, pos, world[j][0], world[j][1], carries[b])
            weight[:, block] = _unit_regressor(rot, pos, kin.ee_rotation, kin.ee_position,
                                               np.ones(n))
        external = np.hstack([samples.load_kg[:, None],
                              samples.load_kg[:, None] * samples.load_com])
        return cls(list(bodies), links, weight, external)

    def along(self, tensor, gravity):
        return np.tensordot(np.asarray(gravity, dtype=float), tensor, axes=1)

    def external_loads(self, gravity):
        return np.einsum('mikp,mp->mik', self.along(self.weight, gravity), self.external)

    def loads(self, theta, gravity):
        return self.external_loads(gravity) + self.along(self.links, gravity) @ theta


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
        links.append(LinkInertial(link=_child_link(model, j), joint=model.names[j],
                                  urdf_mass=float(inertia.mass),
                                  urdf_com=np.array(inertia.lever, dtype=float),
                                  mass=float(mass), com=com, mass_std=float(std[0]),
                                  com_std=std[1:]))
    return links


def identify_link_inertia(load_model, samples, noise=None, mode='identify',
                          mass_prior=DEFAULT_MASS_PRIOR, com_prior=DEFAULT_COM_PRIOR):
    """
    Identify the mass and CoM of every body a sensor carries, or say why the URDF's are kept.

    noise: (M, n) one sigma of each reading (the s:<sensor> columns), or None to estimate
    each sensor's from its residuals.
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
    regressor = GravityRegressor.build(load_model, samples, bodies)
    fit, factor = fit_links(load_model, regressor, samples, noise, mass_prior, com_prior)
    masses = fit.phi[0::4]
    if not fit.converged or np.any(masses <= 0.0):
        result.note = ('from the URDF: the joint fit did not reach physical '
                       'values (a mass <= 0 or no convergence); check the load records')
        return result
    names = [(_child_link(model, j), p) for j in bodies for p in PARAMETERS]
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
    links = regressor.along(regressor.links, gravity)
    sigma = sensor_noise(load_model, regressor, theta0, samples, noise)

    def solve(sigma, start, info):
        return solve_bilinear(base, links, samples.readings, sigma, start, theta0, info, scale)

    fit = solve(sigma, theta0, prior_info)
    for _ in range(0 if noise is not None else NOISE_ROUNDS):
        # The first fit's residuals are closer to the noise than the URDF model's were.
        sigma = np.repeat([[rms_sigma(r) for r in fit.residual.T]], len(samples), axis=0)
        fit = solve(sigma, fit.phi, prior_info)
    eig, vectors = np.linalg.eigh(factor.T @ fit.blocks.free.sum(axis=0) @ factor)
    weak = vectors[:, eig < WEAK_INFORMATION]
    if weak.shape[1]:
        held = inverse.T @ weak
        fit = solve(sigma, fit.phi, prior_info + HOLD_INFORMATION * held @ held.T)
    return fit, factor
