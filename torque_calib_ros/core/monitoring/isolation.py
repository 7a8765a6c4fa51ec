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
"""
from dataclasses import dataclass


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
