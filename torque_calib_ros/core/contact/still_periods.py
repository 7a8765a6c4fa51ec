"""
What the estimator keeps of the arm at rest, for ~/zero and ~/identify_payload.

The last seconds of the current still period, and the mean inputs of the most recent
still periods.
"""
from collections import deque
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.model.stillness import StillDetector

# Fewer paired samples than this in a window are not an average worth zeroing on.
MIN_WINDOW_SAMPLES = 10


@dataclass
class PeriodMean:
    positions: np.ndarray   # mean joint positions
    readings: np.ndarray    # mean gauge readings
    count: int              # paired samples averaged
    start: float            # arrival time of the first and last [s]
    end: float


class _Sum:
    """Running sums of one still period."""

    def __init__(self, t, positions, readings):
        self.positions = np.array(positions, dtype=float)
        self.readings = np.array(readings, dtype=float)
        self.count, self.start, self.end = 1, t, t

    def add(self, t, positions, readings):
        self.positions += positions
        self.readings += readings
        self.count += 1
        self.end = t

    def mean(self):
        return PeriodMean(self.positions / self.count, self.readings / self.count,
                          self.count, self.start, self.end)


class StillPeriods:
    """
    Paired samples while the joints are still, by arrival time.

    A still period counts (for identification) once it has lasted `min_duration`; the
    `keep` most recent such periods are kept, the current one included when it qualifies.
    """

    def __init__(self, still_velocity, min_duration, keep):
        self.still = StillDetector(still_velocity)
        self.min_duration = min_duration
        self.keep = keep
        self.periods = deque(maxlen=keep)
        self.last_sample = None       # arrival time of the last paired sample
        self._since = None            # still_since of the period being summed
        self._sum = None
        self._recent = deque()

    def joint_state(self, t, positions, velocities, role):
        """One joint state at time t; role: what the stream's Segmenter said of it."""
        self.still.update(t, positions, velocities, role)

    def add(self, t, positions, readings):
        """One paired sample (joint positions, all gauge readings) that arrived at t."""
        self.last_sample = t
        since = self.still.still_since
        if since != self._since:
            self._close()
            self._since = since
        if since is None:
            return
        positions = np.asarray(positions, dtype=float)
        readings = np.asarray(readings, dtype=float)
        if self._sum is None:
            self._sum = _Sum(t, positions, readings)
        else:
            self._sum.add(t, positions, readings)
        self._recent.append((t, positions, readings))
        while self._recent[0][0] < t - self.min_duration:
            self._recent.popleft()

    def _qualifies(self, total):
        return total is not None and total.end - total.start >= self.min_duration * 0.999

    def _close(self):
        if self._qualifies(self._sum):
            self.periods.append(self._sum.mean())
        self._sum = None
        self._recent.clear()

    def still_for(self, now):
        return self.still.still_for(now)

    def recent(self):
        """Return the mean of the last min_duration s of the current still period, or None."""
        if not self._qualifies(self._sum):
            return None
        items = self._recent
        return PeriodMean(np.mean([i[1] for i in items], axis=0),
                          np.mean([i[2] for i in items], axis=0), len(items),
                          items[0][0], items[-1][0])

    def recent_periods(self):
        """Return the most recent qualifying still periods, oldest first (at most `keep`)."""
        periods = list(self.periods)
        if self._qualifies(self._sum):
            periods.append(self._sum.mean())
        return periods[-self.keep:]
