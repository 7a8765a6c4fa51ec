"""
Validation: samples CSV with the true wrench in true_* columns; force errors per phase.

The sim's validation routine tells on sim/phase what the arm does from which stamp on
(nodes/sim.py); errors are summarised for the phases that measure the estimator (still
pushes, and pushes while moving at each speed), besides the phantom force: the error on
ticks with no contact at all.
"""
import bisect
import csv

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.sim.routine import MOVING, STILL

WRENCH_COLUMNS = ('fx', 'fy', 'fz', 'tx', 'ty', 'tz')
TRUTH_COLUMNS = tuple(f'true_{c}' for c in WRENCH_COLUMNS)


def truth_columns(path):
    """Read the optional true_* columns (ee axes) of simulated files, for an error report."""
    try:
        with open(path, 'r', encoding='utf-8-sig', newline='') as f:
            rows = [r for r in csv.DictReader(f) if any(v for v in r.values())]
    except OSError as e:
        raise InputError(f'cannot read {path}: {e.strerror}') from None
    if not rows or any(c not in rows[0] for c in TRUTH_COLUMNS):
        return None
    try:
        return np.array([[float(r[c]) for c in TRUTH_COLUMNS] for r in rows])
    except (TypeError, ValueError):
        raise InputError(f'{path}: the true_* columns are not all numbers') from None


class Phases:
    """The sim's phases as (first stamp in ns, phase) in stamp order."""

    def __init__(self):
        self.starts = []

    def add(self, phase, start):
        bisect.insort(self.starts, (start, phase))

    def of(self, stamp):
        """Phase of the tick stamped `stamp` [ns]; None before the first phase heard."""
        k = bisect.bisect_right(self.starts, (stamp, chr(0x10FFFF))) - 1
        return self.starts[k][1] if k >= 0 else None

    def evaluated(self):
        """List the phases that measure the estimator: still first, then by speed."""
        names = {phase for _, phase in self.starts}
        moving = sorted((p for p in names if p.startswith(MOVING + ' ')),
                        key=lambda p: float(p.split()[1]))
        return ([STILL] if STILL in names else []) + moving


def phase_errors(phases, stamps, errors, true_forces):
    """
    Force RMS (per axis) error per evaluated phase: {phase: {'rms', 'phantom', 'ticks'}}.

    `errors` and `true_forces` (N, 3) belong to `stamps` [ns]; the phantom is the force RMS
    (per axis) over the ticks with no true force (nan when there are none).
    """
    labels = [phases.of(t) for t in stamps]
    errors, true_forces = np.asarray(errors), np.asarray(true_forces)
    out = {}
    for phase in phases.evaluated():
        rows = np.array([label == phase for label in labels], dtype=bool)
        if not rows.any():
            continue
        free = rows & ~np.any(true_forces, axis=1)
        out[phase] = {'rms': force_rms(errors[rows]), 'phantom': force_rms(errors[free]),
                      'ticks': int(rows.sum())}
    return out
