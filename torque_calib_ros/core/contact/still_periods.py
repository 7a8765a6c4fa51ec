"""
What the estimator keeps of the arm at rest, for ~/zero and ~/identify_payload.

The last seconds of the current still period, and the mean inputs of the most recent
still periods.
"""
from collections import deque

from torque_calib_ros.core.model.stillness import StillAverage, StillDetector, StillMean

# Fewer paired samples than this in a window are not an average worth zeroing on: the
# offsets carry no noise of their own, and bias every estimate after (a calibration sample,
# whose noise goes into its fit with it, needs fewer: stillness.py MIN_SAMPLES). ~/zero
# refuses such a window with the count; recent() gives it.
MIN_WINDOW_SAMPLES = 10
# A still period's mean inputs (core/model/stillness.py): positions, readings, count,
# start, end.
PeriodMean = StillMean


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
        self._since = None            # still_since of the period being averaged
        # The current period: every sample since it began (total) and its last
        # min_duration s (recent). Any count: ~/zero says how many it had.
        self._period = StillAverage(min_duration, min_samples=1)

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
        if since is not None:
            self._period.add(t, positions, readings)

    def _qualifies(self):
        period = self._period
        return period.count > 0 and period.end - period.start >= self.min_duration * 0.999

    def _close(self):
        if self._qualifies():
            self.periods.append(self._period.total())
        self._period.clear()

    def still_for(self, now):
        return self.still.still_for(now)

    def recent(self):
        """Return the mean of the last min_duration s of the current still period, or None."""
        return self._period.recent() if self._qualifies() else None

    def recent_periods(self):
        """Return the most recent qualifying still periods, oldest first (at most `keep`)."""
        periods = list(self.periods)
        if self._qualifies():
            periods.append(self._period.total())
        return periods[-self.keep:]
