"""
The at-rest check: a wrench that stays far above its own covariance while the arm is still.

At rest without contact the contact wrench should be noise. When its mean over a still
period stays many standard deviations (Mahalanobis, with the per-sample covariance) from
zero, something the model does not know of loads the tool: a payload not set, drifted
gauges, or real contact. The check says so; it cannot tell which.
"""
from dataclasses import dataclass
import math

import numpy as np


@dataclass
class RestFinding:
    still_for: float    # s
    force: float        # |mean force| [N]
    moment: float       # |mean moment| [N m]
    sigmas: float       # Mahalanobis distance of the mean from zero

    def text(self):
        return (f'at rest for {self.still_for:.1f} s with a wrench of {self.force:.3g} N, '
                f'{self.moment:.3g} N m ({self.sigmas:.0f} sigma): a payload not set '
                '(payload_mass, payload_com, ~/identify_payload), gauges drifted (call '
                '~/zero), or real contact')


class RestCheck:
    """Mean contact wrench of the current still period, against its covariance."""

    def __init__(self, hold_time, threshold):
        self.hold_time = hold_time
        self.threshold = threshold
        self._since = None
        self._sum = np.zeros(6)
        self._count = 0
        self._covariance = None

    def restart(self):
        """Forget the wrenches so far: the model changed (payload set, zeroed)."""
        self._since = None

    def add(self, still_since, wrench, covariance):
        """One published wrench; still_since: start of the current still period or None."""
        if still_since != self._since:
            self._since, self._sum, self._count = still_since, np.zeros(6), 0
        if still_since is None:
            return
        self._sum += wrench
        self._count += 1
        self._covariance = covariance

    def distance(self):
        """Mahalanobis distance of the period's mean wrench from zero (nan before any)."""
        if not self._count:
            return math.nan
        mean = self._sum / self._count
        return float(math.sqrt(max(0.0, mean @ np.linalg.pinv(self._covariance) @ mean)))

    def finding(self, now, still_since):
        """Return a RestFinding when the check fails now, else None."""
        if still_since is None or still_since != self._since or not self._count:
            return None
        still_for = now - still_since
        sigmas = self.distance()
        if still_for < self.hold_time or not sigmas > self.threshold:
            return None
        mean = self._sum / self._count
        return RestFinding(still_for, float(np.linalg.norm(mean[:3])),
                           float(np.linalg.norm(mean[3:])), sigmas)
