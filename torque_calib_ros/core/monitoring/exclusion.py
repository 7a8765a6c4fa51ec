"""
Which sensors the published solve uses: exclusion of faulty ones, re-admission after hold.

A sensor named faulty leaves the solve (when the settings allow exclusion) and comes back
once it has been clear of faults, and its reading has agreed with its prediction from the
others (when the residual test can say), for `hold_time`: a fault that comes and goes is
not re-admitted at every quiet sample. Each change of the rows in the solve restarts the
residual window (`on_change`), whose sums hold only samples of the same rows. The solve on
the remaining rows is refused when they no longer determine the wrench.
"""
import numpy as np

# A solve whose geometric condition exceeds this is no longer determined by its rows.
DETERMINED_CONDITION = 1e6


class Exclusion:
    """The usable sensors in the solve, and when each excluded one was last seen faulty."""

    def __init__(self, estimator, unknowns, settings, on_change):
        m = len(estimator.usable)
        self.settings = settings
        self._estimator = estimator
        self._unknowns = unknowns
        self._on_change = on_change
        self.active = np.ones(m, dtype=bool)
        self.used = m           # active.sum(), kept with every change of active
        self.version = 0        # counts the changes of active
        self.last_bad = np.full(m, -np.inf)

    def all_in(self):
        """Say whether every usable sensor is in the solve."""
        return self.used == len(self.active)

    def exclude(self, k):
        """Take sensor k out of the solve, when exclusion is allowed."""
        if self.settings.exclude_faulty and self.active[k]:
            self.active[k] = False
            self.used -= 1
            self.version += 1
            self._on_change()

    def readmit(self, t, bad, reasons, agree):
        """
        Re-admit excluded sensors clear of faults (and agreeing, when known) for hold_time.

        bad: this sample's per-sensor faults; reasons: index -> reason, the re-admitted
        ones' dropped; agree: each sensor's agreement over the residual window, None when
        the residual test is off (then only the per-sensor checks hold a sensor out).
        """
        if self.used == len(self.active):
            return
        for j in np.flatnonzero(~self.active):
            if j in bad or (agree is not None and not agree[j]):
                self.last_bad[j] = t
            elif t - self.last_bad[j] >= self.settings.hold_time:
                self.active[j] = True
                self.used += 1
                self.version += 1
                reasons.pop(j, None)
                self._on_change()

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
