"""
Static calibration samples from streams: detect still periods, average the gauges.

The calibrate node feeds this with joint states and paired gauge samples and polls it;
one averaged sample per still period. No ROS here: times are plain seconds.
"""
from collections import deque
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.model.segments import Segmenter, SegmentRule
from torque_calib_ros.core.model.stillness import StillDetector

# An average over fewer paired gauge samples than this is refused (a stream that barely
# arrived is not a static sample).
MIN_AVERAGED = 3


@dataclass
class StaticSample:
    stamp: float            # mean stamp of the averaged gauge samples [s]
    positions: np.ndarray   # mean joint positions
    readings: np.ndarray    # mean gauge readings
    count: int              # gauge samples averaged
    speed: float            # largest joint speed seen in the window [rad/s or m/s]
    noise: np.ndarray       # one sigma of each mean reading (see mean_uncertainty)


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


class AveragingWindow:
    """Paired (positions, readings) of the last `length` seconds (by arrival time)."""

    def __init__(self, length):
        self.length = length
        self._items = deque()

    def add(self, t, stamp, positions, readings, speed):
        self._items.append((t, stamp, positions, readings, speed))
        while self._items and self._items[0][0] < t - self.length:
            self._items.popleft()

    def clear(self):
        self._items.clear()

    def average(self, now, since=None):
        """Mean over the window ending at `now` (and not before `since`); None if too few."""
        start = now - self.length if since is None else max(now - self.length, since)
        items = [i for i in self._items if i[0] >= start]
        if len(items) < MIN_AVERAGED:
            return None
        return StaticSample(stamp=float(np.mean([i[1] for i in items])),
                            positions=np.mean([i[2] for i in items], axis=0),
                            readings=np.mean([i[3] for i in items], axis=0),
                            noise=mean_uncertainty([i[3] for i in items]),
                            count=len(items), speed=max(i[4] for i in items))


class AutoCapture:
    """
    One averaged sample per still period, once the joints have been still long enough.

    A still period ends at a split of the joint stream (core/model/segments.py): a rig that holds
    a pose and then reports the next one gives one sample per pose, zero velocities or not.
    """

    def __init__(self, still_velocity, still_time, average_window, rule=None):
        self.still = StillDetector(still_velocity)
        self.segments = None if rule is None else Segmenter(rule)
        self.window = AveragingWindow(average_window)
        self.still_time = still_time
        self._captured_since = None   # still_since of the period already sampled

    def follow(self, rule):
        """Split the joint stream by this robot's SegmentRule from now on (the robot is known)."""
        self.segments = Segmenter(rule)

    def joint_state(self, t, stamp, positions, velocities=None):
        """One joint state, arrived at t (the clock of poll) with its header stamp."""
        if self.segments is None:
            self.segments = Segmenter(SegmentRule.default(len(positions)))
        role = self.segments.update(stamp, positions, velocities)
        # A continuous joint's still pose at +-pi reads either sign: unwrapped, it averages.
        self.still.update(t, self.segments.unwrapped, velocities, role)

    def gauge(self, t, stamp, positions, readings):
        """One gauge sample with the joint positions paired with it."""
        if self.segments is not None:
            positions = self.segments.unwrap(positions)
        self.window.add(t, stamp, positions, readings, self.still.speed)

    def load_changed(self, t):
        """
        Start the window over and wait for the arm to move: a sample must not mix two loads.

        The still period the change fell in counts as sampled, so an operator who sets
        load_mass and load_com one after the other gets no sample in between; the next one
        comes from the next pose (or from ~/capture).
        """
        self.still.restart(t)
        self.window.clear()
        self._captured_since = self.still.still_since

    def poll(self, now):
        """Return the sample of the current still period when it is due, else None."""
        since = self.still.still_since
        if since is None or since == self._captured_since:
            return None
        if now - since < self.still_time:
            return None
        sample = self.window.average(now, since=since)
        if sample is not None:
            self._captured_since = since
        return sample

    def capture_now(self, now):
        """
        Return the operator's sample: the last window, still or not (None if no data).

        It counts as this still period's sample, so auto capture does not take the same
        pose twice.
        """
        sample = self.window.average(now)
        if sample is not None and self.still.still_since is not None:
            self._captured_since = self.still.still_since
        return sample
