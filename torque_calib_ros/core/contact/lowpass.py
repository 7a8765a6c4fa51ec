"""A first-order low-pass filter for a stamped vector stream, exact for uneven sample times."""
import math

import numpy as np


class LowPass:
    """
    y += (1 - exp(-2 pi fc dt)) (x - y), dt from the samples' own times.

    The same cutoff at any rate, and a late or missing sample does not distort it. A gap
    longer than `max_gap` (or time going back) starts over from the new sample: stale
    history is not blended into fresh data.
    """

    def __init__(self, cutoff_hz, max_gap):
        self.cutoff_hz = cutoff_hz
        self.max_gap = max_gap
        self._t = None
        self._y = None

    def update(self, t, x):
        x = np.asarray(x, dtype=float)
        if self._t is None or not 0.0 <= t - self._t <= self.max_gap:
            self._y = x.copy()
        else:
            alpha = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * (t - self._t))
            self._y += alpha * (x - self._y)
        self._t = t
        return self._y
