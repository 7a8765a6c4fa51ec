"""
The payload on the tool: its checks, and identifying mass and centre of mass from statics.

At rest the wrench on the tool from a payload of mass m with centre of mass c (ee frame) is,
with g_k gravity in ee axes at pose k:  f_k = m g_k,  tau_k = c x f_k = -[g_k]x (m c),
linear in (m, m c). m is fixed by one pose; c needs gravity along two or more ee directions.
"""
from dataclasses import dataclass
import math

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.robot import skew_stack

MAX_PAYLOAD_MASS = 1000.0   # kg
MIN_POSES = 3
# Gravity directions (as lines: +e and -e count as one) at least this far apart determine
# the centre of mass; closer ones leave its component along them to the noise.
MIN_GRAVITY_SPREAD = 15.0   # deg


def check_payload_mass(value):
    if not (isinstance(value, (int, float)) and math.isfinite(value)
            and 0.0 <= value <= MAX_PAYLOAD_MASS):
        raise InputError(f'payload_mass must be a number from 0 to {MAX_PAYLOAD_MASS:g} kg, '
                         f'got {value!r}')
    return float(value)


def check_payload_com(value):
    try:
        values = list(value)
    except TypeError:
        values = [value]
    if len(values) != 3 or not all(isinstance(v, float) and math.isfinite(v) for v in values):
        raise InputError(f'payload_com must be 3 finite numbers [x, y, z] in m (ee frame), '
                         f'got {[v if isinstance(v, str) else float(v) for v in values]}')
    return np.array(values)


@dataclass(frozen=True)
class Payload:
    """A point mass fixed to the tool: centre of mass in the ee frame [m]."""

    mass: float = 0.0
    com: tuple = (0.0, 0.0, 0.0)


@dataclass
class PayloadFit:
    mass: float
    com: np.ndarray        # ee frame [m]
    mass_std: float
    com_std: np.ndarray
    poses: int
    spread_deg: float      # largest angle between the gravity directions used

    def text(self):
        com = ', '.join(f'{c:.4f}' for c in self.com)
        std = ', '.join(f'{s:.4f}' for s in self.com_std)
        return (f'mass {self.mass:.4f} +- {self.mass_std:.4f} kg, com [{com}] +- [{std}] m '
                f'from {self.poses} still periods (gravity directions up to '
                f'{self.spread_deg:.0f} deg apart)')


def gravity_spread(gravity_ee):
    """Return the largest angle [deg] between the lines of the gravity directions."""
    unit = gravity_ee / np.linalg.norm(gravity_ee, axis=1, keepdims=True)
    cosines = np.clip(np.abs(unit @ unit.T), 0.0, 1.0)
    return float(np.degrees(np.arccos(cosines.min())))


def identify_payload(wrenches, covariances, gravity_ee):
    """
    Fit (m, m c) to static wrenches ON the tool (ee axes, moment about the ee origin).

    wrenches (K, 6), covariances (K, 6, 6), gravity_ee (K, 3). Weighted least squares; the
    standard errors are scaled up by the fit's own scatter when it exceeds the covariance
    (model error the covariance does not know of). InputError says why when it cannot.
    """
    wrenches = np.asarray(wrenches, dtype=float)
    gravity_ee = np.asarray(gravity_ee, dtype=float)
    poses = len(wrenches)
    if poses < MIN_POSES:
        raise InputError(f'only {poses} still periods seen; identification needs at least '
                         f'{MIN_POSES} in different orientations')
    spread = gravity_spread(gravity_ee)
    if spread < MIN_GRAVITY_SPREAD:
        raise InputError(f'the centre of mass is not determined: in all {poses} still periods '
                         f'gravity was along one ee direction (within {spread:.1f} deg); turn '
                         f'the tool so that gravity points along two or more ee directions '
                         f'at least {MIN_GRAVITY_SPREAD:g} deg apart')
    a = np.zeros((poses, 6, 4))
    a[:, :3, 0] = gravity_ee
    a[:, 3:, 1:] = -skew_stack(gravity_ee)
    weights = np.linalg.inv(covariances)
    normal = np.einsum('kji,kjl,klm->im', a, weights, a)
    rhs = np.einsum('kji,kjl,kl->i', a, weights, wrenches)
    cov = np.linalg.inv(normal)
    x = cov @ rhs
    r = wrenches - a @ x
    dof = 6 * poses - 4
    scatter = float(np.einsum('ki,kij,kj->', r, weights, r)) / dof
    cov = cov * max(1.0, scatter)
    mass, first_moment = x[0], x[1:]
    if not mass > 0.0:
        raise InputError(f'the fitted mass is {mass:.4g} kg: no payload to identify (or a '
                         'contact during the still periods, or drifted gauges: ~/zero)')
    com = first_moment / mass
    # c = h / m: first-order propagation.
    jac = np.hstack([-com[:, None] / mass, np.eye(3) / mass])
    com_cov = jac @ cov @ jac.T
    return PayloadFit(float(mass), com, float(math.sqrt(cov[0, 0])),
                      np.sqrt(np.diag(com_cov)), poses, spread)


def static_wrenches(estimator, periods):
    """
    Total wrench ON the tool (ee axes, moment about the ee origin) at each still period.

    From the period's mean joint positions and gauges, with no payload subtracted: what
    identification fits. -> (wrenches (K, 6), covariances of the means (K, 6, 6), gravity in
    ee axes (K, 3)).
    """
    wrenches, covariances, gravity = [], [], []
    for period in periods:
        estimate = estimator.estimate(period.positions, period.readings)
        kin = estimator.loads.evaluate(estimator.robot.configuration(period.positions))
        to_ee = ee_transform(estimator, kin)
        wrenches.append(to_ee @ estimate.wrench)
        covariances.append(to_ee @ estimate.covariance @ to_ee.T / period.count)
        gravity.append(kin.ee_rotation.T @ estimator.robot.gravity)
    return np.array(wrenches), np.array(covariances), np.array(gravity)


def ee_transform(estimator, kin):
    """6x6 map from the estimator's output frame to ee axes about the ee origin."""
    if estimator.frame == 'ee':
        return np.eye(6)
    rotate = np.zeros((6, 6))
    rotate[:3, :3] = rotate[3:, 3:] = kin.ee_rotation.T
    if estimator.moment_about == 'frame':
        # About the base origin: m_E = m_0 - p_E x f.
        shift = np.eye(6)
        shift[3:, :3] = -skew_stack(kin.ee_position[None, :])[0]
        rotate = rotate @ shift
    return rotate
