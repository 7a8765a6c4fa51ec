"""
What a samples file says of the arm's motion: the joint motion for estimate, a check for fit.

The file's rows are split into segments (core/model/segments.py) at time gaps and at position
jumps no joint can make; the motion is differentiated within segments only, and a file
whose every row is its own segment is a file of independent static poses. The line this
returns says what was assumed, so a user sees it.
"""
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.joint_motion import derivative_delay, joint_motion
from torque_calib_ros.core.model.segments import IGNORED, segment_rows, Segmentation
from torque_calib_ros.core.model.stillness import STILL_VELOCITY

MS = 1e3


@dataclass
class FileMotion:
    velocities: np.ndarray        # (N, n) or None: still
    accelerations: np.ndarray     # (N, n) or None
    text: str                     # what was assumed, for the user
    segmentation: Segmentation = None

    def lines(self):
        """Return the lines to print: the dynamics, then the segments found."""
        return [self.text, f'stamps and positions: {self.segmentation.text()}']


def _filters(bandwidth, stages, zero_phase):
    plural = 's' if stages > 1 else ''
    if zero_phase:
        return f'{bandwidth:g} Hz, {stages} filter stage{plural} forward and backward, no delay'
    delay = stages * derivative_delay(bandwidth) * MS
    return (f'{bandwidth:g} Hz, {stages} causal filter stage{plural} as the node, '
            f'acceleration delay {delay:.0f} ms')


# Where the joint motion of a file comes from.
STATIC, NO_INERTIA, POSES, COLUMNS, VELOCITIES, POSITIONS = range(6)


def motion_source(samples, dynamics, has_inertia, segmentation):
    """Decide where the file's joint motion comes from: one of STATIC .. POSITIONS."""
    if dynamics == 'static':
        return STATIC
    if not has_inertia:
        return NO_INERTIA
    advancing = int(np.sum(segmentation.role != IGNORED))
    if len(samples.stamp) > 1 and segmentation.single() == advancing:
        # No row has a neighbour to differentiate with: each is a pose of its own.
        return POSES
    if samples.velocities is not None:
        return COLUMNS if samples.accelerations is not None else VELOCITIES
    return POSITIONS


def motion_text(source, samples, bandwidth, zero_phase):
    """One line: what the estimate assumes of the file's joint motion."""
    if source == STATIC:
        return "dynamics: static (the links' weight only; joint motion not used)"
    if source == NO_INERTIA:
        return 'dynamics: static (the model has no link mass to move)'
    if source == POSES:
        what = ('velocities from the v: columns, no accelerations'
                if samples.velocities is not None else 'taken as still')
        return (f'dynamics: full; read as {len(samples)} independent static poses (no row has '
                f'a neighbour in its segment to differentiate with): {what}')
    if source == COLUMNS:
        return 'dynamics: full, joint motion from the v: and a: columns'
    if source == VELOCITIES:
        return ('dynamics: full, velocities from the v: columns, accelerations differentiated '
                f'over the stamps ({_filters(bandwidth, 1, zero_phase)})')
    return ('dynamics: full, joint motion differentiated from the positions over the stamps '
            f'({_filters(bandwidth, 2, zero_phase)})')


def joint_motion_of(samples, dynamics, bandwidth, rule, has_inertia=True, zero_phase=True):
    """
    Return the FileMotion of a samples file for estimate.

    From the v: and a: columns when the file has them; else differentiated over the stamps
    within each segment (zero-phase, or the node's causal filters). A file of single-row
    segments is read as independent static poses. rule: the robot's SegmentRule.
    """
    segmentation = segment_rows(rule, samples.stamp, samples.positions, samples.velocities)
    source = motion_source(samples, dynamics, has_inertia, segmentation)
    text = motion_text(source, samples, bandwidth, zero_phase)
    if source in (STATIC, NO_INERTIA):
        return FileMotion(None, None, text, segmentation)
    if source == POSES:
        return FileMotion(samples.velocities, None, text, segmentation)
    if source == COLUMNS:
        return FileMotion(samples.velocities, samples.accelerations, text, segmentation)
    velocities, accelerations = joint_motion(samples.stamp, samples.positions,
                                             samples.velocities, bandwidth, zero_phase,
                                             segmentation=segmentation)
    return FileMotion(velocities, accelerations, text, segmentation)


def refuse_moving(path, samples, joint_names):
    """Raise InputError naming the first row whose v: columns say the arm moves."""
    if samples.velocities is None:
        return
    fast = np.abs(samples.velocities) > STILL_VELOCITY
    if fast.any():
        m, k = np.argwhere(fast)[0]
        raise InputError(
            f'{path}: row {samples.file_rows()[m]}, column v:{joint_names[k]}: the joint moves '
            f'at {samples.velocities[m, k]:.3g}, faster than {STILL_VELOCITY} (still): fit '
            'calibrates on still samples; estimate takes moving ones')
