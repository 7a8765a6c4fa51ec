"""
Is the arm still, and what did it read meanwhile (calibrate, ~/zero, ~/identify_payload).

The one detector of still periods (StillDetector) and the one averager of their inputs
(StillAverage: calibrate's samples, ~/zero's window, ~/identify_payload's periods).

Still means every joint slower than `still_velocity` since the joints last moved; a new
segment of the joint stream at another pose (core/model/segments.py: a jump) ends a still period
even when the velocities never move, as when a rig holds one pose and reports the next.
"""
from collections import deque
from dataclasses import dataclass
import math

import numpy as np

from torque_calib_ros.core.model.segments import IGNORED, SAME, STEP_TOLERANCE

# The calibrate and estimator nodes' default still_velocity, and what `fit` calls moving.
STILL_VELOCITY = 0.01   # rad/s or m/s
# The fewest paired samples StillAverage averages (a stream that barely arrived is not a
# static sample): three give the two lag-1 products mean_uncertainty needs to tell
# correlated gauge noise from white. A calibration sample carries that noise into the fit,
# which weights it by it, so a short window costs weight, not bias; ~/zero asks for more
# (core/contact/still_periods.py MIN_WINDOW_SAMPLES), as its offsets carry no noise.
MIN_SAMPLES = 3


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


@dataclass
class StillMean:
    """The mean inputs of paired samples (StillAverage)."""

    positions: np.ndarray   # mean joint positions
    readings: np.ndarray    # mean gauge readings
    count: int              # paired samples averaged
    start: float            # arrival time of the first and last [s]
    end: float
    stamp: float = None     # mean stamp of the samples [s], when they came with one
    speed: float = 0.0      # largest joint speed seen while they came [rad/s or m/s]
    noise: np.ndarray = None   # one sigma of each mean reading (mean_uncertainty)


def mean_uncertainty(values):
    """
    One sigma of the mean of each column of `values` (samples x sensors).

    The window's standard deviation over the square root of an effective count: gauge
    noise is rarely white (filters, slow drift), and with lag-1 autocorrelation rho an AR(1)
    process has n (1 - rho) / (1 + rho) independent samples' worth of information.
    """
    values = np.asarray(values, dtype=float)
    n = len(values)
    centred = values - values.mean(axis=0)
    variance = np.mean(centred**2, axis=0)
    lagged = np.mean(centred[1:] * centred[:-1], axis=0)
    rho = np.clip(np.divide(lagged, variance, out=np.zeros_like(variance),
                            where=variance > 0), 0.0, 0.99)
    effective = np.maximum(n * (1.0 - rho) / (1.0 + rho), 1.0)
    return np.sqrt(variance * n / max(n - 1, 1) / effective)


class StillAverage:
    """
    Paired samples (joint positions, gauge readings) averaged, by arrival time.

    recent(): over the last `window` seconds, from the samples themselves (with their
    noise); total(): over every sample since clear(), from running sums, so a still period
    of hours costs no memory. Fewer than `min_samples` give no mean (None).
    """

    def __init__(self, window, min_samples=MIN_SAMPLES):
        self.window = window
        self.min_samples = min_samples
        self._items = deque()
        self.count = 0                 # samples since clear()
        self.start = self.end = None   # arrival time of the first and last of them
        self._positions = self._readings = None   # their sums
        self._speed = 0.0

    def add(self, t, positions, readings, stamp=None, speed=0.0):
        """One paired sample that arrived at t (stamp: its own, if any; speed: the joints')."""
        positions = np.asarray(positions, dtype=float)
        readings = np.asarray(readings, dtype=float)
        self._items.append((t, stamp, positions, readings, speed))
        while self._items[0][0] < t - self.window:
            self._items.popleft()
        if self.count == 0:
            self._positions, self._readings = positions.copy(), readings.copy()
            self.start, self._speed = t, speed
        else:
            self._positions += positions
            self._readings += readings
            self._speed = max(self._speed, speed)
        self.count += 1
        self.end = t

    def clear(self):
        self._items.clear()
        self.count, self.start, self.end, self._speed = 0, None, None, 0.0
        self._positions = self._readings = None

    def recent(self, now=None, since=None):
        """Mean of the window ending at `now` (the last sample's time), not before `since`."""
        if not self._items:
            return None
        now = self._items[-1][0] if now is None else now
        start = now - self.window if since is None else max(now - self.window, since)
        items = [i for i in self._items if i[0] >= start]
        if len(items) < self.min_samples:
            return None
        stamps = [i[1] for i in items]
        readings = [i[3] for i in items]
        return StillMean(positions=np.mean([i[2] for i in items], axis=0),
                         readings=np.mean(readings, axis=0), count=len(items),
                         start=items[0][0], end=items[-1][0],
                         stamp=None if None in stamps else float(np.mean(stamps)),
                         speed=max(i[4] for i in items), noise=mean_uncertainty(readings))

    def total(self):
        """Mean of every sample since clear() (no noise: the samples are not kept)."""
        if self.count < max(self.min_samples, 1):
            return None
        return StillMean(self._positions / self.count, self._readings / self.count,
                         self.count, self.start, self.end, speed=self._speed)
