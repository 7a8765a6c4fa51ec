"""
What an identification of the arm's dynamics is: bodies' inertials, offsets and friction.

The types that core/identification writes and estimation reads (core/files keeps them in
the calibration YAML). Each moving body's 10 inertial parameters replace the URDF's; each
sensor's reading gains a constant offset and, on a joint sensor, its joint's friction:

    z_i = C_i L_i + b_i + o_i + v_i w_j + c_i tanh(w_j / w_c)     (gauge units)

with w_j the velocity of sensor i's joint and w_c FRICTION_VELOCITY (a smoothed sign, so
that a joint at rest reads no Coulomb term and the least squares stays linear in c_i).
"""
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np
import pinocchio as pin

# The smoothed sign's width [rad/s]: below it a joint's Coulomb friction fades to zero.
FRICTION_VELOCITY = 0.02
# Pinocchio's order of a body's dynamic parameters (inertia about the body frame origin).
PARAMETER_NAMES = ('mass', 'mc_x', 'mc_y', 'mc_z', 'I_xx', 'I_xy', 'I_yy', 'I_xz', 'I_yz',
                   'I_zz')
TERMS = ('inertia', 'offsets', 'friction')
# A joint this far beyond where the identification run took it is beyond its data [rad].
RANGE_MARGIN = 0.1


def coulomb(velocity, width=FRICTION_VELOCITY):
    """Return the smoothed sign of a joint velocity: the Coulomb term's regressor."""
    return np.tanh(np.asarray(velocity, dtype=float) / width)


def pseudo_inertia(parameters):
    """Return the 4 x 4 pseudo-inertia [[Sigma, h], [h^T, m]] of dynamic parameters."""
    m, h = parameters[0], parameters[1:4]
    ixx, ixy, iyy, ixz, iyz, izz = parameters[4:]
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    out = np.empty((4, 4))
    out[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    out[:3, 3] = out[3, :3] = h
    out[3, 3] = m
    return out


@dataclass
class BodyInertial:
    """One moving body's identified inertial parameters (Pinocchio's order, body frame)."""

    joint: str                 # the joint that moves the body
    link: str
    parameters: np.ndarray     # (10,) PARAMETER_NAMES [kg, kg m, kg m^2]
    urdf: np.ndarray           # (10,) the prior it started from

    def inertia_for(self, urdf_inertia):
        """Return the pinocchio.Inertia that replaces the URDF's (`urdf_inertia`, unused)."""
        return pin.Inertia.FromDynamicParameters(np.asarray(self.parameters, dtype=float))

    @property
    def mass(self):
        return float(self.parameters[0])

    @property
    def com(self):
        return np.asarray(self.parameters[1:4]) / self.parameters[0]


@dataclass
class SensorTerms:
    """What a sensor's reading gains beyond its loads (gauge units; 0 when not identified)."""

    offset: float = 0.0
    viscous: float = 0.0       # per rad/s of its joint
    coulomb: float = 0.0


@dataclass
class DynamicsModel:
    """An identification of the arm's dynamics from a run of it moving."""

    terms: List[str]                       # of TERMS, as chosen by held-out error
    bodies: List[BodyInertial]
    sensors: Dict[str, SensorTerms]
    data: dict                             # what it came from: file, sha256, rows, seconds
    held_out_force_rms: Dict[str, float]   # candidate -> phantom force RMS [N]
    friction_velocity: float = FRICTION_VELOCITY
    weak: List[str] = field(default_factory=list)   # directions kept at the URDF prior
    note: Optional[str] = None
    # What the run did not excite, when it was written anyway (identify --force).
    warnings: List[str] = field(default_factory=list)
    # The held-out figures on data that neither fitted nor chose the model (the report set).
    report: dict = field(default_factory=dict)

    def beyond_run(self, positions, joint_names):
        """
        Say how far rows go beyond the joint ranges of the run it came from, or None.

        positions (N, joints). -> (rows beyond by more than RANGE_MARGIN, the joints that
        go beyond), or None when nothing does (or the run's ranges are not recorded).
        """
        check = RangeCheck(self, joint_names)
        check.update_many(positions)
        return (check.beyond, check.joints()) if check.beyond else None

    @property
    def name(self):
        """Return its name among the candidates (held_out_force_rms's key)."""
        return model_name(self.terms, self.friction_velocity)


class RangeCheck:
    """
    Count the joint states beyond the joint ranges of the run a DynamicsModel came from.

    The one definition for a file (update_many: estimate) and a stream (update, a joint
    state at a time: the estimator node, estimate --bag): a joint more than RANGE_MARGIN
    outside what the run covered is beyond the data, where the identified model
    extrapolates. Without identified bodies or recorded ranges nothing is ever beyond.
    """

    def __init__(self, dynamics, joint_names):
        ranges = (dynamics.data.get('joint_range') or {}) if (
            dynamics is not None and dynamics.bodies) else {}
        self.joint_names = list(joint_names)
        self._index = np.array([k for k, n in enumerate(self.joint_names) if n in ranges],
                               dtype=int)
        known = [ranges[self.joint_names[k]] for k in self._index]
        self._lower = np.array([lo for lo, _ in known], dtype=float) - RANGE_MARGIN
        self._upper = np.array([hi for _, hi in known], dtype=float) + RANGE_MARGIN
        self.total = self.beyond = 0
        self.per_joint = np.zeros(len(self.joint_names), dtype=int)

    def update_many(self, positions):
        """Count rows of positions (N, joints): -> (N,) bool, True where beyond."""
        p = np.atleast_2d(np.asarray(positions, dtype=float))[:, self._index]
        out = (p < self._lower) | (p > self._upper)
        rows = out.any(axis=1)
        self.total += len(p)
        self.beyond += int(np.sum(rows))
        self.per_joint[self._index] += np.sum(out, axis=0)
        return rows

    def update(self, positions):
        """Count one joint state's positions (joints,): True when it is beyond."""
        if not len(self._index):
            # Nothing known to be beyond (no identified bodies): every joint state of the
            # node passes here, so skip the array work.
            self.total += 1
            return False
        return bool(self.update_many(positions)[0])

    def joints(self):
        """Return the joints that went beyond, in the robot's order."""
        return [self.joint_names[k] for k in np.flatnonzero(self.per_joint)]

    def counts(self):
        """Return {joint: joint states beyond} of the joints that went beyond."""
        return {self.joint_names[k]: int(self.per_joint[k])
                for k in np.flatnonzero(self.per_joint)}

    def text(self):
        """Say how many joint states went beyond, and where, or None when none did."""
        if not self.beyond:
            return None
        return (f'{self.beyond} of {self.total} joint states go beyond the joint ranges of the '
                f"run the dynamics were identified on ({', '.join(self.joints())}): the "
                'identified model extrapolates there (record a run that covers them)')


def model_name(terms, friction_velocity):
    """Name a candidate model: its terms, and the Coulomb width when it has friction."""
    if not terms:
        return 'urdf'
    width = f' (Coulomb {friction_velocity:g} rad/s)' if 'friction' in terms else ''
    return '+'.join(terms) + width


class ReadingTerms:
    """A DynamicsModel's offsets and friction for the usable sensors of an estimator."""

    def __init__(self, dynamics, used, joint_names):
        m = len(used)
        self.dynamics = dynamics        # what they came from (its run's ranges: RangeCheck)
        self.offsets = np.zeros(m)
        self.viscous, self.coulomb = np.zeros(m), np.zeros(m)
        self.joint = np.zeros(m, dtype=int)
        self.width = FRICTION_VELOCITY if dynamics is None else dynamics.friction_velocity
        for k, s in enumerate(used):
            terms = (dynamics.sensors.get(s.spec.name) if dynamics is not None else None)
            if terms is None:
                continue
            self.offsets[k] = terms.offset
            if s.spec.joint is not None and s.spec.joint in joint_names:
                self.joint[k] = joint_names.index(s.spec.joint)
                self.viscous[k], self.coulomb[k] = terms.viscous, terms.coulomb
        self.has_friction = bool(np.any(self.viscous) or np.any(self.coulomb))

    def friction(self, velocities):
        """Return the friction part of the readings (..., m) [gauge units], or None."""
        if not self.has_friction or velocities is None:
            return None
        w = np.asarray(velocities, dtype=float)[..., self.joint]
        return self.viscous * w + self.coulomb * coulomb(w, self.width)
