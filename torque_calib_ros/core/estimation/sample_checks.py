"""
The checks of a WrenchEstimator's arguments and inputs, one definition for one sample or N.

SampleChecks checks one sample (1-D arrays) or N (rows) with the same code and messages;
on N samples the message names the first bad one (from 0). Each check is one compiled pass
(within, finite: NaN and inf fail both); only a failed check looks further to say what is
wrong, so sharing the code costs the 1 kHz sample path nothing.
"""
import numpy as np

from torque_calib_ros.core.compiled import kernel
from torque_calib_ros.core.errors import InputError

MODELS = ('actual_frame', 'compliance')
# Baseline without the paper: each gauge taken as Ctz times the torque about its nominal axis.
NOMINAL = 'nominal'
FRAMES = ('ee', 'base')
# 'full': the links' (and a payload's) inertial loads from the joint velocities and
# accelerations; 'static': their weight only, exact while the arm is still.
DYNAMICS = ('full', 'static')


def check_options(model, frame, dynamics, moment_about, max_condition, robot, calibration):
    """Raise InputError for a WrenchEstimator argument out of its range or a misfit robot."""
    if model not in MODELS + (NOMINAL,):
        raise InputError(f'model must be one of {", ".join(MODELS + (NOMINAL,))}, '
                         f'got {model!r}')
    if frame not in FRAMES:
        raise InputError(f'frame must be ee or base, got {frame!r}')
    if dynamics not in DYNAMICS:
        raise InputError(f'dynamics must be full or static, got {dynamics!r}')
    if moment_about not in ('ee', 'frame'):
        raise InputError(f'moment_about must be ee or frame, got {moment_about!r}')
    if not max_condition >= 1.0:
        raise InputError(f'max_condition must be at least 1, got {max_condition}')
    calibration.check_robot(robot)
    if not np.allclose(robot.gravity, calibration.gravity, rtol=0, atol=1e-6):
        raise InputError(f'the robot model has gravity {list(robot.gravity)}, the '
                         f'calibration {list(calibration.gravity)}: build it with the '
                         "calibration's gravity")


@kernel
def within(values, lower, upper):
    """Whether every row of values (..., width) is finite and within [lower, upper]."""
    flat = values.reshape(-1)
    width = len(lower)
    for k in range(len(flat)):
        # Finite first: inf is within a continuous joint's infinite limits.
        if not (np.isfinite(flat[k]) and lower[k % width] <= flat[k] <= upper[k % width]):
            return False
    return True


@kernel
def finite(values):
    """Whether every value is finite."""
    for x in values.reshape(-1):
        if not np.isfinite(x):
            return False
    return True


def _raise_if(bad, message):
    """Raise InputError(message) if any of `bad` (..., width); of N samples, name the first."""
    bad = bad.any(axis=-1)
    if bad.ndim == 0:
        if bad:
            raise InputError(message)
    elif bad.any():
        raise InputError(f'sample {np.flatnonzero(bad)[0]}: {message}')


class SampleChecks:
    """
    Shapes, NaN and inf, and joint limits of an estimator's inputs.

    count None: one sample, arrays (joints,) and (sensors,); otherwise `count` samples,
    arrays (count, joints) and (count, sensors). Readings are checked for finiteness only
    where usable_index takes them (an unusable gauge may read anything).
    """

    def __init__(self, robot, sensor_count, usable_index):
        self.robot = robot
        self.joints = len(robot.joint_names)
        self.sensors = sensor_count
        self.usable_index = usable_index
        self.lower, self.upper = robot.position_limits()

    def inputs(self, positions, readings, count=None):
        """Return (positions, readings) as float arrays; InputError says what is wrong."""
        positions = self.shaped(positions, self.joints, 'joint positions', count)
        readings = self.shaped(readings, self.sensors, 'gauge readings', count)
        # One pass on the sample path: NaN fails it as a position out of limits does.
        if not within(positions, self.lower, self.upper):
            _raise_if(~np.isfinite(positions), 'joint positions contain NaN or inf')
            self.within_limits(positions)
        self.finite(readings[..., self.usable_index], 'gauge readings')
        return positions, readings

    def motion(self, values, what, count=None):
        """Joint velocities or accelerations (`what`) -> float array, None when not given."""
        if values is None:
            return None
        values = self.shaped(values, self.joints, f'joint {what}', count)
        self.finite(values, f'joint {what}')
        return values

    @staticmethod
    def shaped(values, width, what, count):
        """Return `values` as a float array of one sample's or `count` samples' shape."""
        # C order, as the kernels take them (a copy only of a strided view).
        values = np.ascontiguousarray(values, dtype=float)
        if count is None:
            if values.shape != (width,):
                raise InputError(f'expected {width} {what}, got {values.size}')
        elif values.shape != (count, width):
            raise InputError(f'expected {count} x {width} {what}, got shape {values.shape}')
        return values

    @staticmethod
    def finite(values, what):
        """Raise InputError if `values` hold NaN or inf."""
        # C order for the kernel: a copy only of a strided view (a gather of the usable).
        if not finite(np.ascontiguousarray(values)):
            _raise_if(~np.isfinite(values), f'{what} contain NaN or inf')

    def within_limits(self, positions):
        """Raise the robot's InputError for the first sample far outside the joint limits."""
        if positions.ndim == 1:
            self.robot.check_positions(positions)
            return
        outside = ((positions < self.lower) | (positions > self.upper)).any(axis=1)
        for k in np.flatnonzero(outside):
            try:
                self.robot.check_positions(positions[k])
            except InputError as e:
                raise InputError(f'sample {k}: {e}') from None
