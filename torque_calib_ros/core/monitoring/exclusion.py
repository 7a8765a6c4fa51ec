"""
Which sensors the published solve uses: exclusion of faulty ones, re-admission after hold.

A sensor named faulty leaves the solve (when the settings allow exclusion) and comes back
once it has been clear of faults, and in the consistent set the residual test found (when
it can say), for `hold_time`: a fault that comes and goes is not re-admitted at every quiet
sample. Sooner when its own fault was seen to end and it is needed (isolation.py, Isolator):
after a whole window consistent, when the solve without it does not determine the wrench
or expects it much worse. The residual test's hypotheses cover every sensor, in the solve
or not, so a change of the rows in the solve does not touch its window. The solve on the
remaining rows is refused when they no longer determine the wrench.
"""
import numpy as np

# A solve whose geometric condition exceeds this is no longer determined by its rows.
DETERMINED_CONDITION = 1e6


class Exclusion:
    """The usable sensors in the solve, and when each excluded one was last seen faulty."""

    def __init__(self, estimator, unknowns, settings):
        m = len(estimator.usable)
        self.settings = settings
        self._estimator = estimator
        self._unknowns = unknowns
        self.active = np.ones(m, dtype=bool)
        self.used = m           # active.sum(), kept with every change of active
        self.version = 0        # counts the changes of active
        self.last_bad = np.full(m, -np.inf)
        # Tested samples in a row in which each excluded sensor was clear and consistent.
        self.clear_samples = np.zeros(m, dtype=int)
        # Excluded for a fault of its own that was seen to end (moving again, in range).
        self.recovered = np.zeros(m, dtype=bool)

    def restart(self):
        """Every sensor back in the solve, none held: the model they were judged on changed."""
        if not self.all_in():
            self.active.fill(True)
            self.used = len(self.active)
            self.version += 1
        self.last_bad.fill(-np.inf)
        self.clear_samples.fill(0)
        self.recovered.fill(False)

    def all_in(self):
        """Say whether every usable sensor is in the solve."""
        return self.used == len(self.active)

    def exclude(self, k):
        """Take sensor k out of the solve, when exclusion is allowed."""
        if self.settings.exclude_faulty and self.active[k]:
            self.active[k] = False
            self.used -= 1
            self.version += 1

    def readmit(self, t, bad, reasons, consistent):
        """
        Re-admit excluded sensors clear of faults (and consistent, when known) for hold_time.

        bad: this sample's per-sensor faults; reasons: index -> reason, the re-admitted
        ones' dropped; consistent: each sensor is in the consistent set the residual window
        supports (all False when it supports none), None when the residual test is off
        (then only the per-sensor checks hold a sensor out).
        """
        if self.used == len(self.active):
            return
        for j in np.flatnonzero(~self.active):
            if j in bad or (consistent is not None and not consistent[j]):
                self.last_bad[j] = t
                self.clear_samples[j] = 0
                if j in bad:
                    self.recovered[j] = False
            else:
                self.clear_samples[j] += consistent is not None
                if t - self.last_bad[j] >= self.settings.hold_time:
                    self.admit(j, reasons)

    def admit(self, j, reasons):
        """Put excluded sensor j back in the solve; its reason goes from `reasons`."""
        self.active[j] = True
        self.used += 1
        self.version += 1
        self.clear_samples[j] = 0
        self.recovered[j] = False
        reasons.pop(j, None)

    def excluded(self, names):
        """Return the names of the sensors out of the solve."""
        if self.used == len(self.active):
            return ()
        return tuple(names[k] for k in np.flatnonzero(~self.active))

    def solve(self, system):
        """Solve on the active rows; None when they no longer determine the wrench."""
        if self.used < self._unknowns:
            return None
        # The estimate keeps its mask: a copy, unless it is all rows (the estimator's own).
        est = self._estimator.solve(system, None if self.used == len(self.active)
                                    else self.active.copy())
        return None if est.condition > DETERMINED_CONDITION else est
