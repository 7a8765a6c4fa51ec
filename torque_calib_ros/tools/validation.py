"""Validation files: samples CSV with the true wrench on the tool in true_* columns."""
import csv

import numpy as np

from torque_calib_ros.core.errors import InputError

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
