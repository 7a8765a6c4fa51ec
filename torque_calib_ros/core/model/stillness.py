"""
Is the arm still: the one detector of still periods (calibrate, ~/zero, ~/identify_payload).

Still means every joint slower than `still_velocity` since the joints last moved; a new
segment of the joint stream at another pose (core/model/segments.py: a jump) ends a still period
even when the velocities never move, as when a rig holds one pose and reports the next.
"""
import math

import numpy as np

from torque_calib_ros.core.model.segments import IGNORED, SAME, STEP_TOLERANCE

# The calibrate and estimator nodes' default still_velocity, and what `fit` calls moving.
STILL_VELOCITY = 0.01   # rad/s or m/s


class StillDetector:
    """
    Joints are still when every speed stays below `still_velocity` within a segment.

    Speeds come from the joint state's velocities, or from position differences within
    the segment when the message lacks one (the first state of a segment: still, until the
    next one says otherwise). Positions come unwrapped (core/model/segments.py), so a
    continuous joint standing at +-pi is still.
    """

    def __init__(self, still_velocity):
        self.still_velocity = still_velocity
        self.still_since = None
        self.speed = float('inf')
        self._previous = None

    def update(self, t, positions, velocities, role):
        """One joint state at time t; role: what the stream's Segmenter said of it."""
        if role == IGNORED:
            return
        positions = np.asarray(positions, dtype=float)
        previous, self._previous = self._previous, (t, positions)
        if velocities is not None and all(map(math.isfinite, velocities)):
            # A few joints: Python's max beats numpy's call overhead on every joint state.
            self.speed = float(max(map(abs, velocities), default=0.0))
        elif role != SAME:
            self.speed = 0.0
        elif previous is not None and t > previous[0]:
            dt = t - previous[0]
            self.speed = float(np.max(np.abs(positions - previous[1]), initial=0.0) / dt)
        # A new segment at another pose (a jump, or a gap the arm moved in) is a new still
        # period; after a gap at the same pose the arm has stood still all along.
        moved = role != SAME and (previous is None or np.max(
            np.abs(positions - previous[1]), initial=0.0) > STEP_TOLERANCE)
        if self.speed > self.still_velocity:
            self.still_since = None
        elif self.still_since is None or moved:
            self.still_since = t

    def restart(self, t):
        """Start the still period over (e.g. the load changed while the arm stood still)."""
        if self.still_since is not None:
            self.still_since = t

    def still_for(self, now):
        return 0.0 if self.still_since is None else now - self.still_since
