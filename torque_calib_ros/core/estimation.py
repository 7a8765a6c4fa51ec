"""
External wrench from the gauges: J' (eqs. 19-22), eq. 23, and the full-compliance model.

Both models reduce to A F = y with one row per sensor, solved by noise-weighted least
squares (best linear unbiased for independent sensor noise), damped near singularity.
F is solved in base axes with the moment about the ee origin, then expressed as asked.
"""
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.actual_frame import axis_in_nominal, sensing_row
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation_many import estimate_many
from torque_calib_ros.core.robot import cross_rows, LoadModel, rotate_rows, skew_stack

MODELS = ('actual_frame', 'compliance')
# Baseline without the paper: each gauge taken as Ctz times the torque about its nominal axis.
NOMINAL = 'nominal'
FRAMES = ('ee', 'base')
# 'full': the links' (and a payload's) inertial loads from the joint velocities and
# accelerations; 'static': their weight only, exact while the arm is still.
DYNAMICS = ('full', 'static')
DEFAULT_MAX_CONDITION = 1e3


@dataclass
class LinearSystem:
    """A F = y of one sample (a row per usable sensor), F at the ee in base axes."""

    kin: object
    a: np.ndarray            # (m, n), n = 3 with force_only
    y: np.ndarray            # (m,)
    sigma: np.ndarray        # (m,) noise of each row


@dataclass
class WrenchEstimate:
    wrench: np.ndarray       # (6,) [f; m] ON the tool in the requested axes and reference
    covariance: np.ndarray   # (6, 6) same axes
    condition: float         # geometric (see geometric_condition), before damping
    damped: bool
    system: LinearSystem = None       # what was solved, for the fault monitor
    active: np.ndarray = None         # (m,) bool: the rows used
    solution: np.ndarray = None       # (n,) F in base axes, before any change of frame
    solution_covariance: np.ndarray = None   # (n, n)


def actual_frame_jacobian(axis_direction, axis_point, ee_position):
    """J' (6, n): column i is the ee twist of a unit rotation about actual axis i (eq. 22)."""
    return np.vstack([cross_rows(axis_direction, ee_position - axis_point).T, axis_direction.T])


def geometric_condition(a, column_scale):
    """
    Condition number of A with unit rows and unit-consistent columns.

    Rows normalised so a quiet sensor does not look like a singularity; force columns over
    a characteristic length so N and N m weigh alike. This is what a singular pose raises.
    """
    scaled = a * column_scale
    scaled /= np.linalg.norm(scaled, axis=1, keepdims=True) + np.finfo(float).tiny
    eig = np.linalg.eigvalsh(scaled.T @ scaled)
    return float(np.sqrt(eig[-1] / eig[0])) if eig[0] > 0 else float('inf')


def solve_weighted(a, y, sigma, condition, max_condition=DEFAULT_MAX_CONDITION):
    """
    Minimise sum ((a x - y) / sigma)^2: eq. 23 with weights, the BLUE for independent noise.

    Normal equations (a handful of unknowns); Tikhonov-damped when the geometric
    `condition` exceeds max_condition.
    """
    aw = a / sigma[:, None]
    normal = aw.T @ aw
    damped = condition > max_condition
    if damped:
        normal_damped = normal + np.eye(len(normal)) * (np.trace(normal) / len(normal)
                                                        / max_condition)
        inverse = np.linalg.inv(normal_damped)
        cov = inverse @ normal @ inverse
    else:
        inverse = cov = np.linalg.inv(normal)
    return inverse @ (aw.T @ (y / sigma)), cov, damped


class WrenchEstimator:
    """Calibration + robot -> wrench on the tool from one set of joint positions and gauges."""

    def __init__(self, robot, calibration, model=None, frame='ee', force_only=False,
                 link_gravity=None, max_condition=DEFAULT_MAX_CONDITION,
                 moment_about='ee', dynamics='full'):
        model = model or calibration.model
        if model not in MODELS + (NOMINAL,):
            raise InputError(f'model must be one of {", ".join(MODELS + (NOMINAL,))}, '
                             f'got {model!r}')
        if frame not in FRAMES:
            raise InputError(f'frame must be ee or base, got {frame!r}')
        if dynamics not in DYNAMICS:
            raise InputError(f'dynamics must be full or static, got {dynamics!r}')
        if moment_about not in ('ee', 'frame'):
            raise InputError(f'moment_about must be ee or frame, got {moment_about!r}')
        # 'frame': the moment about the origin of the output frame, as a ROS WrenchStamped in
        # that frame_id means it (same as 'ee' for frame='ee').
        self.moment_about = moment_about
        if not max_condition >= 1.0:
            raise InputError(f'max_condition must be at least 1, got {max_condition}')
        calibration.check_robot(robot)
        if not np.allclose(robot.gravity, calibration.gravity, rtol=0, atol=1e-6):
            raise InputError(f'the robot model has gravity {list(robot.gravity)}, the '
                             f'calibration {list(calibration.gravity)}: build it with the '
                             "calibration's gravity")
        self.model = model
        self.frame = frame
        self.force_only = force_only
        self.max_condition = max_condition
        self.sensor_names = [s.spec.name for s in calibration.sensors]
        self.usable = [k for k, s in enumerate(calibration.sensors) if s.identifiable]
        self.dropped = {s.spec.name: s.reason for s in calibration.sensors if not s.identifiable}
        unknowns = 3 if force_only else 6
        if len(self.usable) < unknowns:
            raise InputError(f'only {len(self.usable)} identifiable sensors; estimating '
                             f'{"a force" if force_only else "a wrench"} needs {unknowns}')
        used = [calibration.sensors[k] for k in self.usable]
        if link_gravity is None:
            link_gravity = calibration.link_gravity
        self.loads = LoadModel(robot, calibration.layout_of(used), link_gravity,
                               calibration.link_inertials)
        self.robot = robot
        # Without any link mass 'full' would model nothing, so it says static.
        self.dynamics = dynamics if self.loads.has_inertia else 'static'
        if model == 'actual_frame':
            self.bias = np.array([s.bias_actual_frame for s in used])
            self.gamma = np.array([s.frame.gamma for s in used])
            self.rows = np.stack([sensing_row(s.frame) for s in used])
            axes = [axis_in_nominal(s.frame) for s in used]
            self.axis_direction = np.stack([a for a, _ in axes])
            self.axis_point = np.stack([p for _, p in axes])
            self.sigma = np.array([s.residual_rms_actual_frame for s in used]) / self.gamma
        else:
            self.bias = np.array([s.bias for s in used])
            self.rows = np.stack([s.compliance for s in used])
            if model == NOMINAL:
                self.rows[:, :5] = 0.0
            self.sigma = np.array([s.residual_rms for s in used])
        # Gauge units whatever the model: what the fault monitor's per-gauge checks compare to.
        self.gauge_noise = np.array([s.residual_rms for s in used])
        if not np.all(self.sigma > 0):
            raise InputError('every sensor needs a positive residual_rms (its noise level)')
        kin = self.loads.evaluate(robot.configuration(np.zeros(len(robot.joint_names))))
        length = float(np.sqrt(np.mean(np.sum((kin.sensor_position - kin.ee_position)**2,
                                              axis=1)))) or 1.0
        self._column_scale = np.array([1.0 / length] * 3 + [1.0] * 3)

    def system(self, kin, readings):
        """Build (A, y) of A F = y for one configuration; F at the ee in base axes."""
        z = readings[self.usable] - self.bias
        rot = kin.sensor_rotation
        weight, moment = kin.link_world[:, :3], kin.link_world[:, 3:]
        if self.model == 'actual_frame':
            direction = rotate_rows(rot, self.axis_direction)
            point = kin.sensor_position + rotate_rows(rot, self.axis_point)
            # tau' = (z - b) / gamma minus the links' own torque about the actual axis.
            own = np.sum(rotate_rows(rot, self.rows[:, :3]) * weight + direction * moment, axis=1)
            return actual_frame_jacobian(direction, point, kin.ee_position).T, z / self.gamma - own
        # C_i X_i F with the map written out: C_f . R^T f + C_t . R^T (m + r x f).
        force_row = rotate_rows(rot, self.rows[:, :3])
        moment_row = rotate_rows(rot, self.rows[:, 3:])
        lever = kin.ee_position - kin.sensor_position
        a = np.concatenate([force_row + cross_rows(moment_row, lever), moment_row], axis=1)
        return a, z - np.sum(force_row * weight + moment_row * moment, axis=1)

    def check_motion(self, values, what):
        """Joint velocities or accelerations -> array, or None when not given."""
        if values is None:
            return None
        values = np.asarray(values, dtype=float)
        if values.shape != (len(self.robot.joint_names),):
            raise InputError(f'expected {len(self.robot.joint_names)} joint {what}, '
                             f'got {values.size}')
        if not np.isfinite(values).all():
            raise InputError(f'joint {what} contain NaN or inf')
        return values

    def check_inputs(self, positions, readings):
        positions = np.asarray(positions, dtype=float)
        readings = np.asarray(readings, dtype=float)
        if positions.shape != (len(self.robot.joint_names),):
            raise InputError(f'expected {len(self.robot.joint_names)} joint positions, '
                             f'got {positions.size}')
        if readings.shape != (len(self.sensor_names),):
            raise InputError(f'expected {len(self.sensor_names)} gauge readings, '
                             f'got {readings.size}')
        if not np.isfinite(positions).all():
            raise InputError('joint positions contain NaN or inf')
        self.robot.check_positions(positions)
        if not np.isfinite(readings[self.usable]).all():
            raise InputError('gauge readings contain NaN or inf')
        return positions, readings

    def linear_system(self, positions, readings, payload=None, velocities=None,
                      accelerations=None):
        """
        Check one sample and build its LinearSystem (every usable sensor's row).

        With a payload (core.payload.Payload) the system is for the contact wrench only.
        Joint velocities and accelerations (None: still) count with dynamics='full'.
        """
        positions, readings = self.check_inputs(positions, readings)
        velocities = self.check_motion(velocities, 'velocities')
        accelerations = self.check_motion(accelerations, 'accelerations')
        q = self.robot.configuration(positions)
        if self.dynamics == 'full':
            kin = self.loads.evaluate(q, velocities, accelerations)
        else:
            kin = self.loads.evaluate(q)
        a, y = self.system(kin, readings)
        if payload is not None and payload.mass:
            # What the payload's weight makes the gauges read is taken out before the solve.
            y = y - a @ kin.point_mass_wrench(payload.mass, payload.com, self.robot.gravity)
        return LinearSystem(kin, a[:, :3] if self.force_only else a, y, self.sigma)

    def estimate(self, positions, readings, payload=None, active=None, velocities=None,
                 accelerations=None):
        """
        Estimate the wrench ON the tool from one sample; contact only with a payload.

        `active` (bool per usable sensor) masks excluded rows.
        """
        return self.solve(self.linear_system(positions, readings, payload, velocities,
                                             accelerations), active)

    def estimate_many(self, positions, readings, payload=None, velocities=None,
                      accelerations=None):
        """
        Estimate for N samples at once (rows of each array): WrenchEstimates.

        The numbers of estimate() on each row, all sensors active, in array code.
        """
        return estimate_many(self, positions, readings, payload, velocities, accelerations)

    def solve(self, system, active=None):
        """Weighted solve of `system` on the active rows (all when None)."""
        kin = system.kin
        active = np.ones(len(system.y), dtype=bool) if active is None else active
        a, y, sigma = system.a[active], system.y[active], system.sigma[active]
        if self.force_only:
            cond = geometric_condition(a, 1.0)
            f, cov3, damped = solve_weighted(a, y, sigma, cond, self.max_condition)
            x, x_cov = f, cov3
            wrench = np.concatenate([f, np.zeros(3)])
            cov = np.zeros((6, 6))
            cov[:3, :3] = cov3
        else:
            cond = geometric_condition(a, self._column_scale)
            wrench, cov, damped = solve_weighted(a, y, sigma, cond, self.max_condition)
            x, x_cov = wrench, cov
        if self.frame == 'ee':
            rot = np.zeros((6, 6))
            rot[:3, :3] = rot[3:, 3:] = kin.ee_rotation.T
            wrench, cov = rot @ wrench, rot @ cov @ rot.T
        elif self.moment_about == 'frame':
            # Base axes about the base origin: m_0 = m_E + p_E x f.
            shift = np.eye(6)
            shift[3:, :3] = skew_stack(kin.ee_position[None, :])[0]
            wrench, cov = shift @ wrench, shift @ cov @ shift.T
        return WrenchEstimate(wrench, cov, cond, damped, system, active, x, x_cov)
