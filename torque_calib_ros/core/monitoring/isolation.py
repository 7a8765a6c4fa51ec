"""
Which consistent set of sensors a window of hypotheses supports: the fault named, or none.

The hypotheses (residual_test.py) leave out none, one or two of every usable sensor,
excluded ones included. The fewest left out that make the rest consistent explain the
window: when exactly one such hypothesis passes, its sensors are named; when several do
and some leave out only sensors already out of the solve, the likeliest of those (the
smallest windowed sum) is the set in use, and nobody new is named on evidence that
ambiguous; otherwise every candidate is listed and none is guessed. A sensor outside the
explanation is in a consistent set, whatever its state: with its own chi-square(1)
evidence (ResidualWindow.clears), that is what re-admits it.

The Isolator acts on the explanation for the fault monitor: it names and excludes the
sensors left out, clears the others of the consistent set, and re-admits before their hold
the recovered sensors the solve needs.
"""
from dataclasses import dataclass

import numpy as np

# An excluded sensor whose window is clean comes back before its hold when the solve
# without it expects the force this many times worse than with it (issue 26: the wrench
# within 1.25x of the solve without the faulty sensor only).
NEEDED_RATIO = 1.25


def force_error(est):
    """Return the expected force error of an estimate (its covariance's), in N."""
    cov = est.solution_covariance
    return float(np.sqrt(max(0.0, np.trace(cov[:3, :3]))))


@dataclass
class Explanation:
    """The left-out sensors of the consistent set found (None: none), and in words."""

    left_out: tuple
    named: tuple      # sensors this window names (a subset of left_out)
    message: str


def explain(window, count, out, names):
    """
    Explain the window of `count` samples; out: each sensor is out of the solve now.

    names: the usable sensors' names, for the message.
    """
    if window.consistent(count):
        return Explanation((), (), 'all sensors agree')
    if window.dof < 2:
        return Explanation(None, (), 'the sensors disagree (one redundant row: the faulty '
                                     'one cannot be named)')
    for size in (1, 2):
        passing = window.passing(size, count)
        if len(passing) == 1:
            return Explanation(passing[0], passing[0], 'a sensor disagreed and was named'
                               if size == 1 else 'two sensors disagreed and were named')
        covered = [h for h in passing if all(out[k] for k in h)]
        if covered:
            return Explanation(covered[0], (), 'consistent without the excluded')
        if passing:
            which = '; '.join(', '.join(names[k] for k in h) for h in passing)
            return Explanation(None, (), f'the sensors disagree (candidates: {which})')
        if not window.pairs:
            break
    which = 'no pair of sensors' if window.pairs else 'no single sensor'
    return Explanation(None, (), f'the sensors disagree ({which} explains it)')


class Isolator:
    """
    Act on the residual test for the monitor: its solve, the sensors named, those needed.

    window: the monitor's ResidualWindow; rows: its Exclusion; names: the usable sensors'.
    """

    def __init__(self, estimator, window, rows, names, unknowns):
        self._estimator = estimator
        self._window = window
        self._rows = rows
        self._names = names
        self._unknowns = unknowns

    def test_solve(self, est, system, tested, out):
        """
        -> the tests' solve of every row in range (None: they do not determine the wrench).

        The published solve serves when it has those rows and the tests' weights.
        """
        if est is not None and out is None and self._rows.all_in():
            return est if tested is system else self._estimator.reweighed(est, tested)
        trusted = self._estimator.all_rows if out is None else ~out
        if trusted.sum() < self._unknowns:
            return None
        return self._estimator.solve(tested, trusted)

    def isolate(self, t, test, bad, reasons, capped):
        """
        Add one sample to the window of hypotheses; -> its Explanation, acted on.

        Named sensors are excluded (the reason said); the others of the consistent set, in
        the solve or not, are clear of the residual test (re-admitted after the hold).
        capped(dof, *stats): caps one sample's statistics (the monitor's seam).
        """
        window, rows, names = self._window, self._rows, self._names
        count = window.add(*capped(window.dof, *window.stats(test)))
        found = explain(window, count, ~rows.active, names)
        for k in found.named:
            reasons[k] = (f'disagrees with the other sensors (windowed residual '
                          f'{window.total(count):.0f} > '
                          f'{window.threshold(window.dof, count):.0f}; consistent without '
                          f'{", ".join(names[j] for j in found.named)})')
            rows.last_bad[k] = t
            rows.exclude(k)
        consistent = np.zeros(len(names), dtype=bool)
        if found.left_out is not None:
            for j in np.flatnonzero(~rows.active):
                consistent[j] = (j not in found.left_out
                                 and window.clears(j, found.left_out, count))
            # Left out again: whatever it recovered from, it is faulty now.
            rows.recovered[list(found.left_out)] = False
        rows.readmit(t, bad, reasons, consistent)
        self.readmit_needed(test.system, reasons)
        return found

    def readmit_needed(self, system, reasons):
        """
        Re-admit before the hold the recovered sensors the solve needs (a window clean).

        A gauge whose own fault was seen to end (stuck moving again, back in range) and
        then a whole window in the consistent set has recovered; the hold only guards
        against a fault that comes and goes. When the rest no longer determine the wrench,
        or expect its force NEEDED_RATIO times worse than with it (a second fault has taken
        another sensor out), waiting would withhold or degrade the wrench for the hold's
        length on that guard alone. A sensor named by the residual test or a jump is not
        seen to recover (a consistent window is weak evidence on a row the others barely
        check): it waits for its hold.
        """
        rows = self._rows
        ready = np.flatnonzero(~rows.active & rows.recovered
                               & (rows.clear_samples >= self._window.window))
        if not len(ready):
            return
        without = rows.solve(system)
        for j in ready:
            mask = rows.active.copy()
            mask[j] = True
            with_it = self._estimator.solve(system, mask)
            if without is None or force_error(without) > NEEDED_RATIO * force_error(with_it):
                rows.admit(j, reasons)
                return
