"""
Per-sensor faults that need no redundancy: a reading out of range, stuck, or jumping alone.

Each gauge is judged by itself (or against the last wrench), so these checks still speak
when too few sensors are left for the residual test to name one:

- range: a reading far outside the range seen in calibration (saturation, absurd values);
- stuck: a reading that stops changing while enough trusted other gauges change;
- jump: a row in the solve far beyond its noise off the last wrench while no other row in
  the solve moves with it (a real contact moves several rows; a jumping gauge only its own).

Also the guard of overflows: an absurd reading (1e300) overflows when squared, in these
checks and in the noise and residual arithmetic, for as long as it is among the readings
kept; then that is expected and must not warn.
"""
import contextlib

import numpy as np

# Gauges that must have changed meanwhile for a quiet one to count as stuck.
STUCK_WITNESSES = 2
# Other rows off the last wrench by more than this many sigmas: a shared jump (a contact).
SHARED_JUMP_SIGMA = 6.0
# Without a calibration range: readings this many noise sigmas from the bias are absurd.
NO_RANGE_SIGMA = 1e6
# Samples after an absurd reading during which its square may still overflow: it is kept
# as the last reading and in the last difference until then.
ABSURD_SAMPLES = 3


def reading_range(calibration, usable):
    """(low, high) gauge readings seen in calibration per usable sensor; NaN when unknown."""
    ranges = [calibration.sensors[k].reading_range for k in usable]
    return tuple(np.array([np.nan if r is None else r[j] for r in ranges]) for j in (0, 1))


class OverflowGuard:
    """Count the samples and say while an absurd reading can still overflow."""

    def __init__(self):
        self.samples = 0
        self.absurd_until = -1

    def quiet(self):
        """Silence overflow while absurd readings are kept: expected then, caught as such."""
        if self.samples <= self.absurd_until:
            return np.errstate(over='ignore', invalid='ignore')
        return contextlib.nullcontext()


class SensorChecks:
    """Range, stuck and jump checks of each usable gauge, per sample."""

    def __init__(self, estimator, calibration, noise, settings, guard):
        self.settings = settings
        self._guard = guard
        lo, hi = reading_range(calibration, estimator.usable)
        span = np.maximum(hi - lo, noise)
        margin = settings.range_margin * span
        self.low = np.where(np.isfinite(lo), lo - margin, estimator.bias - NO_RANGE_SIGMA
                            * noise)
        self.high = np.where(np.isfinite(hi), hi + margin, estimator.bias + NO_RANGE_SIGMA
                             * noise)
        # One test on the sample path: |z - mid| > half is outside [low, high].
        self._mid, self._half = (self.high + self.low) / 2.0, (self.high - self.low) / 2.0
        self._last_change = np.full(len(noise), np.nan)
        # The gauges whose fault at the last check lasts while it does (out of range,
        # stuck), unlike a jump: their end is seen, a recovery the monitor can act on.
        self.lasting = set()

    def out_of_range(self, z):
        """Return the gauges outside [low, high] (bool, m), None when none is."""
        out = np.abs(z - self._mid) > self._half
        if out.any():
            # Its square overflows until it has left the last readings kept.
            self._guard.absurd_until = self._guard.samples + ABSURD_SAMPLES
            return out
        return None

    def check(self, t, z, out, changed, system, last, active):
        """
        Return the per-sensor faults of this sample: index -> reason.

        out: out_of_range(z); changed: each gauge's change since the last sample (None at
        the first); system: the tests' LinearSystem, None when the jump check cannot run
        (asynchronous joints); last: the last wrench solved (base axes), or None; active:
        the sensors in the solve (the witnesses of change).
        """
        bad = {}
        for k in np.flatnonzero(out) if out is not None else ():
            bad[k] = (f'reading {z[k]:.6g} outside the range seen in calibration '
                      f'[{self.low[k]:.6g}, {self.high[k]:.6g}] (saturated or absurd)')
        if changed is None:
            self._last_change.fill(t)
            self.lasting = set(bad)
            return bad
        if changed.all():
            # Every gauge changed: none can be stuck (the usual case with gauge noise).
            self._last_change.fill(t)
        else:
            self._last_change[changed] = t
            self._stuck(t, z, out, active, bad)
        self.lasting = set(bad)
        if last is not None and system is not None:
            self._jump(system, last, active, bad)
        return bad

    def _stuck(self, t, z, out, active, bad):
        """Add the gauges quiet for stuck_time while enough trusted others changed."""
        stuck_time = self.settings.stuck_time
        if t - self._last_change.min() < stuck_time:
            return
        quiet = t - self._last_change >= stuck_time
        # Witnesses of change: gauges still trusted (in range, in the solve), so one faulty
        # gauge cannot make its quiet neighbours look stuck.
        witness = active if out is None else active & ~out
        for k in np.flatnonzero(quiet):
            others = np.sum(witness & (self._last_change > self._last_change[k]))
            if others >= STUCK_WITNESSES:
                bad.setdefault(k, f'reading stuck at {z[k]:.6g} for '
                                  f'{t - self._last_change[k]:.3f} s while {others} other '
                                  'gauges change')

    def _jump(self, system, last, active, bad):
        """Add the one row in the solve off the last wrench by jump_sigma, the others not."""
        # Each row against the previous wrench at this pose: the arm's motion is in the
        # model, a real contact moves several rows, a jumping gauge only its own. Rows out
        # of the solve are faulty or recovering (a stuck gauge moving again jumps): they
        # neither jump nor hide another's jump; the residual test judges them.
        jump_sigma = self.settings.jump_sigma
        with self._guard.quiet():
            surprise = system.y - system.a.dot(last)
            surprise /= system.sigma
            np.abs(surprise, out=surprise)
        if not active.all():
            surprise[~active] = 0.0
        if surprise.max() > jump_sigma:
            jumped = surprise > jump_sigma
            if jumped.sum() == 1 and np.sum(surprise > SHARED_JUMP_SIGMA) == 1:
                k = int(np.argmax(jumped))
                bad.setdefault(k, f'jumped by {surprise[k]:.0f} sigma while the other '
                                  'gauges agree with the last wrench')
