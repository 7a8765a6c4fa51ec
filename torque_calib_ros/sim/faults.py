"""
Gauge faults to inject into simulated readings: stuck, bias jump, saturation, absurd value.

A fault hits one sensor from time `start` on (until `end`, when it recovers); `apply` maps
the healthy readings of a sample to the faulty ones. Faults come in sequences on a real arm
(a gauge recovers as another fails): FaultSequence applies several. No ROS here: the fault
tests, the drill and the campaign use them directly.
"""
from dataclasses import dataclass

import numpy as np

KINDS = ('stuck', 'bias', 'saturate', 'absurd')
ABSURD_VALUE = 1e300


@dataclass
class GaugeFault:
    kind: str
    sensor: int
    start: float
    size: float = 0.0   # bias: the jump; saturate: the rail value (gauge units)
    end: float = np.inf   # healthy again from this time on

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f'fault kind must be one of {", ".join(KINDS)}, got {self.kind!r}')
        self._held = None

    def apply(self, t, readings):
        """Return the readings of time t with this fault applied (a copy)."""
        z = np.array(readings, dtype=float)
        if not self.start <= t < self.end:
            return z
        k = self.sensor
        if self.kind == 'stuck':
            if self._held is None:
                self._held = z[k]
            z[k] = self._held
        elif self.kind == 'bias':
            z[k] += self.size
        elif self.kind == 'saturate':
            z[k] = self.size
        else:
            z[k] = ABSURD_VALUE
        return z


@dataclass
class FaultSequence:
    """Several gauge faults, each with its own interval, applied in turn."""

    faults: tuple

    def apply(self, t, readings):
        """Return the readings of time t with every fault applied (a copy)."""
        z = np.array(readings, dtype=float)
        for fault in self.faults:
            z = fault.apply(t, z)
        return z
