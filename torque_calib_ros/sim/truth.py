"""
A simulated arm whose torque sensors crosstalk: the ground truth for the sim and tests.

Each true sensor reads z = C X F + C L_grav + bias + noise with a full 6-coefficient C,
axial sensitivity included. The default sensors are the paper's Table 1 rows.
"""
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.files.samples import Samples
from torque_calib_ros.core.model.robot import LoadModel
from torque_calib_ros.core.sensor_model.actual_frame import (actual_frame_from_compliance,
                                                             ActualFrame,
                                                             compliance_from_actual_frame,
                                                             nominal_in_actual_rotation)
from torque_calib_ros.core.sensor_model.calibration import Calibration, SensorCalibration
from torque_calib_ros.core.sensor_model.compliance import crosstalk_percent

# Table 1 of Kim, Park, Song (2010): compliance of the nominal sensing elements
# [Cfx, Cfy, Cfz, Ctx, Cty, Ctz] and the crosstalk ratio in percent (last column).
TABLE1 = np.array([
    [29, -13, 0, -50, 4, 368],
    [-3, 43, -9, 780, -112, 438],
    [17, -79, 8, 39, 46, 2019],
    [40, 15, -22, 177, 100, 1523],
    [19, 13, 2, -104, 1, 3402],
    [3, -33, -417, 1251, 222, -459],
    [28, 876, -45, 2640, 146, 10768],
    [4, -6, 2, -35, 12, -537],
], dtype=float)
TABLE1_CROSSTALK_PERCENT = np.array([14, 178, 4, 12, 3, 273, 25, 7], dtype=float)
# Where the simulated operator hangs the calibration weight: the two ends of an L-shaped bar
# on the tool (ee frame, m). Off the tool axis in two directions, so that with the unloaded
# samples the last wrist sensor sees three centres of mass that are not in line.
CALIBRATION_BAR = ((0.1, 0.0, 0.03), (0.0, 0.1, 0.03))
# The simulated joints' Coulomb friction turns over within this speed [rad/s].
TRUE_FRICTION_VELOCITY = 0.01


@dataclass
class TruthSensor:
    compliance: np.ndarray   # (6,) gauge units per N, per N m
    bias: float
    noise: float             # one sigma, gauge units


def table1_sensors(noise_torque=0.005, rng=None):
    """Table 1's rows as true sensors; noise given in N m about the sensing axis."""
    rng = np.random.default_rng(0) if rng is None else rng
    return [TruthSensor(c.copy(), float(rng.uniform(-200, 200)),
                        noise_torque * float(np.linalg.norm(c[3:])))
            for c in TABLE1]


def layout_sensors(count, seed=0):
    """
    Return (true sensors for a layout of `count` sensors, a line saying which).

    Table 1's rows for a layout of 8 (the paper's, config/sensors.yaml); for any other
    count, sensors with random actual frames (random_sensor, from a fixed seed, so every
    file of one layout has the same sensors).
    """
    if count == len(TABLE1):
        return table1_sensors(), "the paper's Table 1 sensors"
    rng = np.random.default_rng(seed)
    return ([random_sensor(rng) for _ in range(count)],
            f'{count} sensors with random actual frames (seed {seed}): Table 1 has '
            f'{len(TABLE1)} rows')


def random_sensor(rng, tilt_deg=8.0, offset=0.03, axial=0.0, reversed_gauge=False,
                  noise_torque=0.005):
    """Draw a sensor with a random actual frame and optional axial sensitivity kappa [m]."""
    gamma = float(rng.uniform(300.0, 3000.0))
    ax, ay = np.deg2rad(rng.uniform(-tilt_deg, tilt_deg, 2))
    if reversed_gauge:
        ax = ax + np.pi
    frame = ActualFrame(gamma, float(ax), float(ay), *rng.uniform(-offset, offset, 2))
    c = compliance_from_actual_frame(frame)
    c[:3] += gamma * axial * nominal_in_actual_rotation(frame.alpha_x, frame.alpha_y)[2]
    return TruthSensor(c, float(rng.uniform(-100, 100)), noise_torque * gamma)


class TruthArm:
    """Gauge readings of the true sensors for joint positions and loads."""

    def __init__(self, robot, layout, sensors, link_gravity=True):
        self.robot = robot
        self.loads = LoadModel(robot, layout, link_gravity)
        self.sensors = list(sensors)
        if len(self.sensors) != len(self.loads.sensor_names):
            raise ValueError(f'one truth sensor per layout sensor: {len(self.sensors)} '
                             f'for {len(self.loads.sensor_names)} (see layout_sensors)')
        # A driver that reports the torque the joint applies (sign: -1 in the layout)
        # reports the gauge negated: the compliance and bias of what it reports.
        sign = np.array([float(spec.sign) for spec in self.loads.layout.sensors])
        self.compliance = np.stack([s.compliance for s in self.sensors]) * sign[:, None]
        self.bias = np.array([s.bias for s in self.sensors]) * sign
        self.noise = np.array([s.noise for s in self.sensors])
        # What the URDF's rigid bodies do not give (none unless set, see joint_terms): a
        # constant offset per sensor and its joint's friction, gauge units.
        names = robot.joint_names
        self.friction_joint = np.array([names.index(s.joint) if s.joint in names else -1
                                        for s in self.loads.layout.sensors])
        self.offset, self.viscous, self.coulomb = (np.zeros(len(self.sensors)) for _ in range(3))

    def joint_terms(self, offset_nm, viscous_nm, coulomb_nm, rng):
        """
        Give every sensor an offset and each joint sensor its joint's friction.

        In N m about its sensing axis (converted with the sensor's gain): offset_nm with a
        random sign per sensor, viscous_nm per rad/s and coulomb_nm opposing the motion, as a
        real joint's friction reads on its sensor (the Coulomb term steps within
        TRUE_FRICTION_VELOCITY, sharper than the identification's model).
        """
        gain = np.linalg.norm(self.compliance[:, 3:], axis=1) * np.sign(self.compliance[:, 5])
        self.offset = offset_nm * gain * rng.choice([-1.0, 1.0], len(gain))
        moved = self.friction_joint >= 0
        self.viscous = viscous_nm * gain * moved
        self.coulomb = coulomb_nm * gain * moved

    def readings(self, positions, wrench_ee=None, load_kg=0.0, load_com=(0.0, 0.0, 0.0),
                 rng=None, velocities=None, accelerations=None):
        """
        Return z for an external wrench ON the tool and a point mass.

        The wrench is in ee axes with the moment about the ee origin; the links' own
        load (full dynamics when velocities or accelerations are given), bias and noise
        (when rng is given) are added.
        """
        return self.measure(positions, wrench_ee, load_kg, load_com, rng, velocities,
                            accelerations)[0]

    def measure(self, positions, wrench_ee=None, load_kg=0.0, load_com=(0.0, 0.0, 0.0),
                rng=None, velocities=None, accelerations=None):
        """Return (z, the whole external wrench on the tool: push plus point mass, ee axes)."""
        kin = self.loads.evaluate(self.robot.configuration(positions), velocities,
                                  accelerations)
        wrench = kin.point_mass_wrench(load_kg, load_com, self.robot.gravity)
        if wrench_ee is not None:
            wrench = wrench + kin.base_from_ee(np.asarray(wrench_ee, dtype=float))
        loads = kin.wrench_maps() @ wrench + kin.link_load
        z = np.einsum('ij,ij->i', self.compliance, loads) + self.bias + self.offset
        if velocities is not None:
            w = np.asarray(velocities, dtype=float)[np.maximum(self.friction_joint, 0)]
            z = z + self.viscous * w + self.coulomb * np.tanh(w / TRUE_FRICTION_VELOCITY)
        if rng is not None:
            z = z + rng.normal(0.0, self.noise)
        return z, kin.ee_from_base(wrench)

    def oracle_calibration(self):
        """Return a Calibration holding the true sensor model: what a perfect fit would give."""
        sensors = []
        for spec, c, b, noise in zip(self.loads.layout.sensors, self.compliance, self.bias,
                                     self.noise):
            sensors.append(SensorCalibration(
                spec=spec, identifiable=True, reason=None, residual_rms=float(noise), rank=7,
                compliance=c.copy(), bias=float(b), crosstalk_percent=crosstalk_percent(c),
                frame=actual_frame_from_compliance(c), bias_actual_frame=float(b),
                residual_rms_actual_frame=float(noise)))
        return Calibration(model='compliance', robot_fingerprint=self.robot.fingerprint,
                           base_frame=self.robot.base_frame,
                           ee_frame=self.loads.layout.ee_frame, gravity=self.robot.gravity,
                           link_gravity=self.loads.link_gravity, samples=0, sensors=sensors)


def random_positions(robot, count, rng, span=np.pi):
    """Joint positions uniform in [-span, span] (within the URDF limits where they are tighter)."""
    model = robot.model
    lower, upper = [], []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        bounded = joint.nq == 1   # continuous joints (cos, sin) have no limits
        lower.append(max(model.lowerPositionLimit[joint.idx_q], -span) if bounded else -span)
        upper.append(min(model.upperPositionLimit[joint.idx_q], span) if bounded else span)
    return rng.uniform(lower, upper, size=(count, len(robot.joint_names)))


def calibration_samples(arm, positions, loads, rng):
    """
    Simulate static samples: every pose once per (mass, com) in `loads` (0 = unloaded).

    Each sample is one noisy reading, so its noise (the s:<sensor> columns) is the sensors'.
    """
    rows = []
    for mass, com in loads:
        for q in positions:
            rows.append((q, mass, com, arm.readings(q, load_kg=mass, load_com=com, rng=rng)))
    m = len(rows)
    return Samples(stamp=np.arange(m, dtype=float), load_kg=np.array([r[1] for r in rows]),
                   load_com=np.array([r[2] for r in rows], dtype=float),
                   positions=np.array([r[0] for r in rows]),
                   readings=np.array([r[3] for r in rows]),
                   noise=np.repeat(arm.noise[None, :], m, axis=0))


def random_wrenches(count, rng, max_force=5.0, max_moment=0.0):
    """External wrenches ON the tool in ee axes: force up to max_force in a random direction."""
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    force = direction * rng.uniform(0.0, max_force, size=(count, 1))
    moment = rng.uniform(-max_moment, max_moment, size=(count, 3))
    return np.hstack([force, moment])
