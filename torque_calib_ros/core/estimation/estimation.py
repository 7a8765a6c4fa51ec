"""
External wrench from the gauges: J' (eqs. 19-22), eq. 23, and the full-compliance model.

Both models reduce to A F = y with one row per sensor, solved by noise-weighted least
squares (best linear unbiased for independent sensor noise), damped near singularity.
F is solved in base axes with the moment about the ee origin, then expressed as asked.
"""
from dataclasses import dataclass
import math

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation_many import estimate_many
from torque_calib_ros.core.estimation.small_linalg import eigenvalues, inverse
from torque_calib_ros.core.model.robot import cross_rows, LoadModel, skew_stack
from torque_calib_ros.core.sensor_model.actual_frame import sensing_row

MODELS = ('actual_frame', 'compliance')
# Baseline without the paper: each gauge taken as Ctz times the torque about its nominal axis.
NOMINAL = 'nominal'
FRAMES = ('ee', 'base')
# 'full': the links' (and a payload's) inertial loads from the joint velocities and
# accelerations; 'static': their weight only, exact while the arm is still.
DYNAMICS = ('full', 'static')
DEFAULT_MAX_CONDITION = 1e3
_TINY = np.finfo(float).tiny


@dataclass
class LinearSystem:
    """A F = y of one sample (a row per usable sensor), F at the ee in base axes."""

    kin: object
    a: np.ndarray            # (m, n), n = 3 with force_only
    y: np.ndarray            # (m,)
    sigma: np.ndarray        # (m,) noise of each row
    # (m,) the links' inertial and Coriolis part of y (what the joint motion adds to the
    # link loads), None while still: its model error is not in sigma (the fault monitor's).
    dynamic: np.ndarray = None


@dataclass
class WrenchEstimate:
    wrench: np.ndarray       # (6,) [f; m] ON the tool in the requested axes and reference
    covariance: np.ndarray   # (6, 6) same axes
    condition: float         # geometric (see solve_weighted), before damping
    damped: bool
    system: LinearSystem = None       # what was solved, for the fault monitor
    active: np.ndarray = None         # (m,) bool: the rows used
    solution: np.ndarray = None       # (n,) F in base axes, before any change of frame
    solution_covariance: np.ndarray = None   # (n, n)


def actual_frame_jacobian(axis_direction, axis_point, ee_position):
    """J' (6, n): column i is the ee twist of a unit rotation about actual axis i (eq. 22)."""
    return np.vstack([cross_rows(axis_direction, ee_position - axis_point).T, axis_direction.T])


class WeightedSolve:
    """
    Minimise sum ((a x - y) / sigma)^2: eq. 23 with weights, the BLUE for independent noise.

    Also the geometric condition of a: with unit rows and unit-consistent columns, rows
    normalised so a quiet sensor does not look like a singularity, force columns over a
    characteristic length (column_scale) so N and N m weigh alike; this is what a singular
    pose raises. Above max_condition the normal equations are Tikhonov-damped. On a 6 x 6
    system the call overhead is the cost: the condition is one eigenvalue call, the
    undamped solve one inverse (small_linalg), each product a BLAS dot.
    """

    def __init__(self, column_scale, max_condition=DEFAULT_MAX_CONDITION):
        column_scale = np.asarray(column_scale, dtype=float)
        self.max_condition = max_condition
        self.scale_squared = column_scale * column_scale
        self._gram_scale = np.outer(column_scale, column_scale)

    def __call__(self, a, y, sigma):
        """-> (x, covariance, geometric condition, damped)."""
        condition = self.condition(a)
        damped = condition > self.max_condition
        return self.weighted(a, y, sigma, damped) + (condition, damped)

    def condition(self, a):
        """Geometric condition of the rows a (see the class)."""
        # A zero row (a sensor that sees nothing here) stays zero instead of dividing by 0.
        geometric = (a.T * (1.0 / ((a * a).dot(self.scale_squared) + _TINY))).dot(a)
        geometric *= self._gram_scale
        eig = eigenvalues(geometric)
        low, high = float(eig[0]), float(eig[-1])
        return math.sqrt(high / low) if low > 0 else math.inf

    def weighted(self, a, y, sigma, damped):
        """-> (x, covariance) of the weighted solve, Tikhonov-damped if `damped`."""
        weighted = a.T * (1.0 / (sigma * sigma))
        gram = weighted.dot(a)
        rhs = weighted.dot(y)
        if damped:
            normal, vec = np.linalg.eigh(gram)
            gain = 1.0 / (normal + normal.sum() / len(normal) / self.max_condition)
            cov = (vec * (normal * gain * gain)).dot(vec.T)
            return vec.dot(gain * vec.T.dot(rhs)), cov
        cov = inverse(gram)
        return cov.dot(rhs), cov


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
            # tau' = (z - b) / gamma is the torque about the actual axis: e . L_i with the
            # actual frame's row e (its J' column, eq. 22, once mapped to the ee).
            self.bias = np.array([s.bias_actual_frame for s in used])
            self.gamma = np.array([s.frame.gamma for s in used])
            self.rows = np.stack([sensing_row(s.frame) for s in used])
            self._scale = 1.0 / self.gamma
            self.sigma = np.array([s.residual_rms_actual_frame for s in used]) / self.gamma
        else:
            self.bias = np.array([s.bias for s in used])
            self.rows = np.stack([s.compliance for s in used])
            if model == NOMINAL:
                self.rows[:, :5] = 0.0
            self._scale = 1.0
            self.sigma = np.array([s.residual_rms for s in used])
        self._w = self.loads.sensor_rows(self.rows)
        # Readings -> the usable ones; a slice (a view) when every sensor is usable.
        self.usable_index = (slice(None) if len(self.usable) == len(self.sensor_names)
                             else np.array(self.usable))
        self.all_rows = np.ones(len(self.usable), dtype=bool)
        self._to_ee = np.zeros((6, 6))   # blockdiag(R^T, R^T), filled per sample
        self._limits = robot.position_limits()
        # Gauge units whatever the model: what the fault monitor's per-gauge checks compare to.
        self.gauge_noise = np.array([s.residual_rms for s in used])
        if not np.all(self.sigma > 0):
            raise InputError('every sensor needs a positive residual_rms (its noise level)')
        kin = self.loads.evaluate(robot.configuration(np.zeros(len(robot.joint_names))))
        length = float(np.sqrt(np.mean(np.sum((kin.sensor_position - kin.ee_position)**2,
                                              axis=1)))) or 1.0
        self._solve = WeightedSolve(np.ones(3) if force_only else
                                    np.array([1.0 / length] * 3 + [1.0] * 3), max_condition)

    def system(self, kin, readings):
        """Build (A, y) of A F = y for one configuration; F at the ee in base axes."""
        # Row i is e_i X_i F (e_i: the sensor's row, C_i or the actual-frame row C_i / gamma)
        # and y_i the scaled gauge less e_i L_i of the links, both in one product each.
        a = kin.ee_jacobian.dot(self._w).T
        y = (readings[self.usable_index] - self.bias) * self._scale + kin.joint_wrench.dot(
            self._w)
        return a, y

    def check_motion(self, values, what):
        """Joint velocities or accelerations -> array, or None when not given."""
        if values is None:
            return None
        values = np.asarray(values, dtype=float)
        if values.shape != (len(self.robot.joint_names),):
            raise InputError(f'expected {len(self.robot.joint_names)} joint {what}, '
                             f'got {values.size}')
        if (values * 0.0).any():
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
        # One comparison on the sample path: NaN fails it as a position out of limits does.
        lower, upper = self._limits
        if not ((positions >= lower) & (positions <= upper)).all():
            if not np.isfinite(positions).all():
                raise InputError('joint positions contain NaN or inf')
            self.robot.check_positions(positions)
        # x * 0 is NaN exactly for NaN and inf, and overflows for nothing.
        if (readings[self.usable_index] * 0.0).any():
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
        weighed = payload is not None and payload.mass
        if self.dynamics == 'full':
            kin = self.loads.evaluate(q, velocities, accelerations, ee_motion=weighed)
        else:
            kin = self.loads.evaluate(q)
        a, y = self.system(kin, readings)
        if weighed:
            # What the payload's weight makes the gauges read is taken out before the solve.
            y = y - a @ kin.point_mass_wrench(payload.mass, payload.com, self.robot.gravity)
        dynamic = None if kin.inertial_wrench is None else kin.inertial_wrench.dot(self._w)
        return LinearSystem(kin, a[:, :3] if self.force_only else a, y, self.sigma, dynamic)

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

    def reweighed(self, estimate, system):
        """
        Solve the rows of `estimate` again, weighed by the sigmas of `system` (same a, y).

        In base axes only (solution, solution_covariance), its condition and damping kept:
        the geometry of the rows is the same, only their weights differ.
        """
        active = estimate.active
        x, x_cov = self._solve.weighted(*self._rows(system, active), estimate.damped)
        return WrenchEstimate(None, None, estimate.condition, estimate.damped, system, active,
                              x, x_cov)

    def _rows(self, system, active):
        """Return (a, y, sigma) of the active rows: the system's own arrays when all are."""
        if active is self.all_rows or active.all():
            return system.a, system.y, system.sigma
        return system.a[active], system.y[active], system.sigma[active]

    def solve(self, system, active=None):
        """Weighted solve of `system` on the active rows (all when None)."""
        kin = system.kin
        active = self.all_rows if active is None else active
        x, x_cov, cond, damped = self._solve(*self._rows(system, active))
        if self.force_only:
            wrench = np.concatenate([x, np.zeros(3)])
            cov = np.zeros((6, 6))
            cov[:3, :3] = x_cov
        else:
            wrench, cov = x, x_cov
        if self.frame == 'ee':
            rot = self._to_ee
            rot[:3, :3] = rot[3:, 3:] = kin.ee_rotation.T
            wrench, cov = rot.dot(wrench), rot.dot(cov).dot(rot.T)
        elif self.moment_about == 'frame':
            # Base axes about the base origin: m_0 = m_E + p_E x f.
            shift = np.eye(6)
            shift[3:, :3] = skew_stack(kin.ee_position[None, :])[0]
            wrench, cov = shift @ wrench, shift @ cov @ shift.T
        return WrenchEstimate(wrench, cov, cond, damped, system, active, x, x_cov)
