"""
What a calibration is: each sensor's fitted model and the links' inertials it used.

The types that calibration writes and estimation reads, below both (core/files reads and
writes them as YAML): the paper's per-sensor result (compliance, actual frame, their
uncertainty, identifiability) and where the links' weight came from.
"""
from dataclasses import dataclass, field
import datetime
from typing import Dict, List, Optional

import numpy as np
import pinocchio as pin

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.layout import SensorLayout, SensorSpec
from torque_calib_ros.core.sensor_model.actual_frame import ActualFrame
from torque_calib_ros.core.sensor_model.dynamics_model import DynamicsModel

DEFAULT_MASS_PRIOR = 0.20   # one sigma, relative to the URDF mass
DEFAULT_COM_PRIOR = 0.020   # one sigma [m], per axis
# A joint sensor's nominal z may differ from its joint's axis by this much (unit vectors):
# the file's rpy are written to 17 digits, an edit moves them by far more.
AXIS_TOLERANCE = 1e-6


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

    def inertia_for(self, urdf_inertia):
        """Return the pinocchio.Inertia with this mass and CoM, the URDF's rotational inertia."""
        return pin.Inertia(float(self.mass), np.asarray(self.com, dtype=float),
                           urdf_inertia.inertia)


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


@dataclass
class SensorCalibration:
    spec: SensorSpec                   # resolved: link, xyz, rpy explicit
    identifiable: bool
    reason: Optional[str]              # why not identifiable, and what to do
    residual_rms: float                # full-compliance fit, gauge units
    rank: int
    compliance: Optional[np.ndarray] = None
    bias: Optional[float] = None
    crosstalk_percent: Optional[float] = None
    frame: Optional[ActualFrame] = None
    frame_std: Optional[np.ndarray] = None     # one sigma of gamma, ax, ay, lx, ly
    axial_sensitivity: Optional[float] = None  # kappa [m]
    residual_rms_actual_frame: Optional[float] = None
    note: Optional[str] = None                 # a limit of an identifiable sensor's fit
    bias_actual_frame: Optional[float] = None  # bias of the 5-parameter fit
    reading_range: Optional[np.ndarray] = None  # (2,) lowest, highest gauge in the samples


@dataclass
class Calibration:
    model: str
    robot_fingerprint: str
    base_frame: str
    ee_frame: str
    gravity: np.ndarray
    link_gravity: bool
    samples: int
    sensors: List[SensorCalibration]
    created: str = field(default_factory=lambda: datetime.datetime.now(
        datetime.timezone.utc).replace(microsecond=0).isoformat().replace('+00:00', 'Z'))
    held_out_force_rms: Dict[str, float] = field(default_factory=dict)
    link_inertia: Optional[LinkInertia] = None   # what the links' weight came from
    goodness_of_fit: Optional[dict] = None       # core.goodness_of_fit, as written
    locked_joints: Dict[str, float] = field(default_factory=dict)
    # The arm's dynamics identified from a run of it moving (core/identification), or None.
    dynamics: Optional[DynamicsModel] = None

    @property
    def link_inertials(self):
        """
        Return what replaces the URDF's inertials in the load model, or None (the URDF's).

        A dynamic identification's bodies (all 10 parameters) when there is one, else the
        static fit's masses and CoMs: the identification starts from the latter as its prior.
        """
        if self.dynamics is not None and self.dynamics.bodies:
            return self.dynamics.bodies
        return None if self.link_inertia is None else self.link_inertia.identified_links
    # Samples the fit left out (core/calibration/outliers.py): [{'row': line, 'reason': text}].
    excluded_samples: List[Dict] = field(default_factory=list)

    def inertials_text(self):
        """Say in one line what the links' loads come from when not the URDF alone, or None."""
        d = self.dynamics
        if d is not None and d.bodies:
            held = d.held_out_force_rms
            chosen, urdf = held.get(d.name), held.get('urdf')
            figures = ('' if chosen is None or urdf is None else
                       f'; held-out phantom force RMS (per axis) {chosen:.3g} N, the URDF '
                       f'{urdf:.3g} N')
            offsets = ', offsets' if 'offsets' in d.terms else ''
            friction = ', friction' if 'friction' in d.terms else ''
            return (f"dynamics: identified from {d.data.get('file', 'a run')} ({len(d.bodies)} "
                    f'bodies{offsets}{friction}{figures})')
        if d is not None and d.note:
            return f'dynamics: {d.note}'
        if self.link_inertials:
            return (f"links' weight: the calibration's identified inertials "
                    f'({len(self.link_inertials)} links)')
        return None

    def check_robot(self, robot):
        """
        Refuse a calibration that cannot be right for `robot` (a core.model.robot.Robot).

        It must be for this URDF (urdf_sha256), and each joint sensor's nominal frame z
        must be its joint's axis as the layout resolves it (a hand-edited or mismatched
        nominal_frame would make every estimate wrong without a word).
        """
        if robot.fingerprint != self.robot_fingerprint:
            raise InputError('calibration is for another robot: its urdf_sha256 '
                             f'{self.robot_fingerprint[:12]}... does not match this URDF '
                             f'({robot.fingerprint[:12]}...)')
        for s in self.sensors:
            if s.spec.joint is not None and s.spec.link is not None:
                check_joint_frame(robot, s.spec)

    def layout_of(self, sensors=None):
        sensors = self.sensors if sensors is None else sensors
        return SensorLayout(ee_frame=self.ee_frame, sensors=tuple(s.spec for s in sensors))

    @property
    def sensor_names(self):
        return [s.spec.name for s in self.sensors]


def _text(vector):
    return '(' + ', '.join(f'{v + 0.0:.4g}' for v in np.round(vector, 6)) + ')'


def check_joint_frame(robot, spec):
    """
    Raise InputError unless a resolved joint sensor's nominal z is its joint's URDF axis.

    Both in the joint frame: the axis as robot.resolve_sensors resolves {name, joint}, the
    calibration's z through its parent link's placement on that joint.
    """
    robot.resolve_sensor(spec)          # the parent link and the joint exist
    model = robot.model
    jid = model.getJointId(spec.joint)
    body = model.frames[model.getFrameId(spec.link, pin.FrameType.BODY)]
    if body.parentJoint != jid:
        raise InputError(f'sensor {spec.name}: nominal frame parent {spec.link} is not moved '
                         f'by joint {spec.joint} in the URDF: the calibration was edited or '
                         'written by another tool; fit again')
    expected = robot.resolve_sensor(SensorSpec(name=spec.name, joint=spec.joint))
    axis = pin.rpy.rpyToMatrix(*expected.rpy)[:, 2]
    z = body.placement.rotation @ pin.rpy.rpyToMatrix(*np.asarray(spec.rpy, dtype=float))[:, 2]
    if np.linalg.norm(z - axis) > AXIS_TOLERANCE:
        raise InputError(f'sensor {spec.name}: nominal frame z {_text(z)} is not joint '
                         f"{spec.joint}'s axis {_text(axis)} in the URDF: the calibration's "
                         'nominal_frame was edited or written by another tool; fit again (or '
                         'write one with the nominal command)')
