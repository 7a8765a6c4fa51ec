"""What a samples file says of the arm's motion: the joint motion for estimate, a check for fit."""
import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.joint_motion import derivative_delay, joint_motion, MAX_GAP

# The calibrate node's default still_velocity: slower joints are still.
STILL_SPEED = 0.01   # rad/s or m/s
MS = 1e3


def is_time_series(stamps):
    """Whether rows are ticks of one recording: increasing stamps, most closer than MAX_GAP."""
    steps = np.diff(stamps)
    return len(stamps) > 1 and bool(np.all(steps > 0)) and float(np.median(steps)) <= MAX_GAP


def _filters(bandwidth, stages, zero_phase):
    plural = 's' if stages > 1 else ''
    if zero_phase:
        return f'{bandwidth:g} Hz, {stages} filter stage{plural} forward and backward, no delay'
    delay = stages * derivative_delay(bandwidth) * MS
    return (f'{bandwidth:g} Hz, {stages} causal filter stage{plural} as the node, '
            f'acceleration delay {delay:.0f} ms')


def joint_motion_of(samples, dynamics, bandwidth, has_inertia=True, zero_phase=True):
    """
    Return (velocities, accelerations, one line saying where they come from).

    From the v: and a: columns when the file has them; else, when the rows are a time
    series, differentiated over the stamps (zero-phase, or the node's causal filters);
    else still. None, None: still.
    """
    if dynamics == 'static':
        return None, None, "dynamics: static (the links' weight only; joint motion not used)"
    if not has_inertia:
        return None, None, 'dynamics: static (the model has no link mass to move)'
    series = is_time_series(samples.stamp)
    if samples.velocities is not None:
        if samples.accelerations is not None:
            return (samples.velocities, samples.accelerations,
                    'dynamics: full, joint motion from the v: and a: columns')
        if not series:
            return (samples.velocities, None, 'dynamics: full, velocities from the v: columns, '
                    'no accelerations (the rows are not a time series to differentiate)')
        _, accelerations = joint_motion(samples.stamp, samples.positions, samples.velocities,
                                        bandwidth, zero_phase)
        return (samples.velocities, accelerations,
                'dynamics: full, velocities from the v: columns, accelerations differentiated '
                f'over the stamps ({_filters(bandwidth, 1, zero_phase)})')
    if not series:
        return None, None, ('dynamics: full, but no v: columns and the stamps are not a time '
                            'series: the samples are taken as still')
    velocities, accelerations = joint_motion(samples.stamp, samples.positions,
                                             bandwidth=bandwidth, zero_phase=zero_phase)
    return (velocities, accelerations, 'dynamics: full, joint motion differentiated from the '
            f'positions over the stamps ({_filters(bandwidth, 2, zero_phase)})')


def refuse_moving(path, samples, joint_names):
    """Raise InputError naming the first row whose v: columns say the arm moves."""
    if samples.velocities is None:
        return
    fast = np.abs(samples.velocities) > STILL_SPEED
    if fast.any():
        m, k = np.argwhere(fast)[0]
        raise InputError(
            f'{path}: row {samples.file_rows()[m]}, column v:{joint_names[k]}: the joint moves '
            f'at {samples.velocities[m, k]:.3g}, faster than {STILL_SPEED} (still): fit '
            'calibrates on still samples; estimate takes moving ones')
