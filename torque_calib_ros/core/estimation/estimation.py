"""
External wrench from the gauges: J' (eqs. 19-22), eq. 23, and the full-compliance model.

Both models reduce to A F = y with one row per sensor (sensor_rows), solved by
noise-weighted least squares (weighted_solve: best linear unbiased for independent sensor
noise), damped near singularity. F is solved in base axes with the moment about the ee
origin, then expressed as asked (solution_frame). Each of those equations is one compiled
kernel (core.compiled); a sample's step calls them once, estimate_many (estimation_many)
in their loop forms over N samples.
"""
from dataclasses import dataclass
import time

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation_many import estimate_many
from torque_calib_ros.core.estimation.sample_checks import check_options, SampleChecks
from torque_calib_ros.core.estimation.sensor_rows import gauge_part, SensorRows, system_one
from torque_calib_ros.core.estimation.solution_frame import SolutionFrame
from torque_calib_ros.core.estimation.weighted_solve import (column_scale, DEFAULT_MAX_CONDITION,
                                                             WeightedSolve)
from torque_calib_ros.core.model.kinematics_many import BatchLoadModel
from torque_calib_ros.core.model.robot import cross_rows, LoadModel, point_mass_wrench
from torque_calib_ros.core.sensor_model.dynamics_model import ReadingTerms


class SampleKinematics:
    """What a sample's step keeps of its kinematics: the ee's pose and motion (base axes)."""

    __slots__ = ('ee',)

    def __init__(self, ee):
        self.ee = ee   # (7, 3) rows: rotation (3), position, angular velocity, acceleration

    ee_rotation = property(lambda self: self.ee[:3])
    ee_position = property(lambda self: self.ee[3])
    ee_motion = property(lambda self: self.ee[4:])

    def point_mass_wrench(self, mass, com_ee, gravity):
        """robot.point_mass_wrench of this sample."""
        return point_mass_wrench(mass, com_ee, gravity, self.ee_rotation, self.ee_motion)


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
    condition: float         # geometric (see weighted_solve), before damping
    damped: bool
    system: LinearSystem = None       # what was solved, for the fault monitor
    active: np.ndarray = None         # (m,) bool: the rows used
    solution: np.ndarray = None       # (n,) F in base axes, before any change of frame
    solution_covariance: np.ndarray = None   # (n, n)


def actual_frame_jacobian(axis_direction, axis_point, ee_position):
    """J' (6, n): column i is the ee twist of a unit rotation about actual axis i (eq. 22)."""
    return np.vstack([cross_rows(axis_direction, ee_position - axis_point).T, axis_direction.T])


class WrenchEstimator:
    """Calibration + robot -> wrench on the tool from one set of joint positions and gauges."""

    def __init__(self, robot, calibration, model=None, frame='ee', force_only=False,
                 link_gravity=None, max_condition=DEFAULT_MAX_CONDITION,
                 moment_about='ee', dynamics='full'):
        model = model or calibration.model
        check_options(model, frame, dynamics, moment_about, max_condition, robot, calibration)
        self.model, self.frame, self.moment_about = model, frame, moment_about
        self.force_only, self.max_condition, self.robot = force_only, max_condition, robot
        self.sensor_names = [s.spec.name for s in calibration.sensors]
        self.usable = [k for k, s in enumerate(calibration.sensors) if s.identifiable]
        self.dropped = {s.spec.name: s.reason for s in calibration.sensors if not s.identifiable}
        self.unknowns = unknowns = 3 if force_only else 6
        if len(self.usable) < unknowns:
            raise InputError(f'only {len(self.usable)} identifiable sensors; estimating '
                             f'{"a force" if force_only else "a wrench"} needs {unknowns}')
        used = [calibration.sensors[k] for k in self.usable]
        self.loads = LoadModel(robot, calibration.layout_of(used),
                               calibration.link_gravity if link_gravity is None
                               else link_gravity, calibration.link_inertials)
        # Without any link mass 'full' would model nothing, so it says static.
        self.dynamics = dynamics if self.loads.has_inertia else 'static'
        rows = SensorRows.of(model, used)
        if rows.gamma is not None:
            self.gamma = rows.gamma
        # An identification's offsets and friction (none without one): the offsets join the
        # bias, the friction is taken out of each moving sample's readings.
        self.terms = ReadingTerms(calibration.dynamics, used, robot.joint_names)
        # bias is read per sample: rezero() puts a new zero (core.contact.tare) in its place.
        # scale: gauge units -> the rows' units, per sensor (the identification's too).
        self.rows, self.bias, self.scale = rows.rows, rows.bias + self.terms.offsets, rows.scale
        self.sigma, self.gauge_noise = rows.sigma, rows.gauge_noise
        self.batch = BatchLoadModel(self.loads)
        chain = self.batch.chain
        # The compiled kernels' arguments of the chain (system_one), for every per-sample caller.
        self.chain = chain.floats, chain.ints, chain.link_gravity
        self._still = np.zeros(len(robot.joint_names))
        # Readings -> the usable ones; a slice (a view) when every sensor is usable.
        self.usable_index = (slice(None) if len(self.usable) == len(self.sensor_names)
                             else np.array(self.usable))
        self.all_rows = np.ones(len(self.usable), dtype=bool)
        # The parts estimate_many shares: the input checks, the change of frame, the solve.
        self.checks = SampleChecks(robot, len(self.sensor_names), self.usable_index)
        self.solution_frame = SolutionFrame(frame, moment_about, force_only)
        kin = self.loads.evaluate(robot.configuration(np.zeros(len(robot.joint_names))))
        self.solver = WeightedSolve(column_scale(kin, force_only), max_condition)

    def rezero(self, bias):
        """Take `bias` (per usable sensor, gauge units) as the gauges' zero from now on."""
        bias = np.asarray(bias, dtype=float)
        if bias.shape != self.bias.shape:
            raise InputError(f'a new zero needs {len(self.bias)} biases, got {bias.shape}')
        self.bias = bias

    def check_motion(self, values, what):
        """Joint velocities or accelerations -> array, or None when not given."""
        return self.checks.motion(values, what)

    def check_inputs(self, positions, readings):
        """Return one sample's (positions, readings) as arrays; InputError says what is wrong."""
        return self.checks.inputs(positions, readings)

    def linear_system(self, positions, readings, payload=None, velocities=None,
                      accelerations=None):
        """
        Check one sample and build its LinearSystem (every usable sensor's row).

        With a payload (core.contact.payload.Payload) the system is for the contact wrench only.
        Joint velocities and accelerations (None: still) count with dynamics='full'.
        """
        positions, readings = self.check_inputs(positions, readings)
        velocities = self.check_motion(velocities, 'velocities')
        accelerations = self.check_motion(accelerations, 'accelerations')
        moving = self.dynamics == 'full' and (velocities is not None
                                              or accelerations is not None)
        if not moving:
            velocities = accelerations = None
        z = gauge_part(readings, self.usable_index, self.bias, self.scale,
                       self.terms.friction(velocities))
        a, y, dynamic, ee = system_one(
            *self.chain, self.rows, z, positions,
            self._still if velocities is None else velocities,
            self._still if accelerations is None else accelerations, moving)
        kin = SampleKinematics(ee)
        if payload is not None and payload.mass:
            # What the payload's weight makes the gauges read is taken out before the solve.
            y = y - a @ kin.point_mass_wrench(payload.mass, payload.com, self.robot.gravity)
        return LinearSystem(kin, np.ascontiguousarray(a[:, :3]) if self.force_only else a, y,
                            self.sigma, dynamic if moving and self.loads.link_gravity else None)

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

        The fast form of estimate() (the reference) on each row, all sensors active, in
        array code; its checks, constants and damping rule are estimate()'s own.
        """
        return estimate_many(self, positions, readings, payload, velocities, accelerations)

    def warm_up(self, calls=200):
        """Run the step before the first real sample (warm_up): -> (seconds, step's median)."""
        return warm_up(self, calls)

    def reweighed(self, estimate, system):
        """
        Solve the rows of `estimate` again, weighed by the sigmas of `system` (same a, y).

        In base axes only (solution, solution_covariance), its condition and damping kept:
        the geometry of the rows is the same, only their weights differ.
        """
        active = estimate.active
        x, x_cov = self.solver.weighted(*self._rows(system, active), estimate.damped)
        return WrenchEstimate(None, None, estimate.condition, estimate.damped, system, active,
                              x, x_cov)

    def _rows(self, system, active):
        """Return (a, y, sigma) of the active rows: the system's own arrays when all are."""
        if active is self.all_rows or active.all():
            return system.a, system.y, system.sigma
        return system.a[active], system.y[active], system.sigma[active]

    def solve(self, system, active=None):
        """Weighted solve of `system` on the active rows (all when None)."""
        active = self.all_rows if active is None else active
        x, x_cov, cond, damped = self.solver(*self._rows(system, active))
        kin = system.kin
        wrench, cov = self.solution_frame.one(kin.ee_rotation, kin.ee_position, x, x_cov)
        return WrenchEstimate(wrench, cov, cond, damped, system, active, x, x_cov)


def warm_up(estimator, calls=200):
    """
    Run an estimator's step before the first real sample: -> (seconds to be ready, median).

    The first call of each kernel compiles it, or loads it from the cache (core.compiled),
    the batch paths' loops included: a node calls this before it subscribes, so that no
    message waits for it. Then `calls` steps (kinematics and loads, solve) of a moving
    sample at the middle of the joint ranges give the step's median cost [s].
    """
    e = estimator
    lower, upper = e.robot.position_limits()
    middle = np.where(np.isfinite(lower) & np.isfinite(upper), (lower + upper) / 2, 0.0)
    readings, motion = np.zeros(len(e.sensor_names)), np.full(len(middle), 0.1)
    start = time.perf_counter()
    e.estimate(middle, readings)
    moving = e.estimate(middle, readings, velocities=motion, accelerations=motion)
    e.reweighed(moving, moving.system)   # the fault monitor's own solve
    e.estimate_many(middle[None], readings[None])
    e.estimate_many(middle[None], readings[None], velocities=motion[None],
                    accelerations=motion[None])
    ready = time.perf_counter() - start
    times = np.empty(calls)
    for k in range(calls):
        begin = time.perf_counter()
        e.estimate(middle, readings, velocities=motion, accelerations=motion)
        times[k] = time.perf_counter() - begin
    return ready, float(np.median(times)) if calls else float('nan')
