"""
Samples CSV: the calibration data, and the calibrate node's crash-safe journal.

Header: stamp,load_kg,load_com_x,load_com_y,load_com_z,q:<joint>...,z:<sensor>...[,s:<sensor>...]
One row per averaged static sample. load_kg is the known weight at the tool (0 = unloaded),
load_com_* its centre of mass in ee_frame [m] (optional columns, default 0). s:<sensor>
(optional, all sensors or none) is the one-sigma noise of the recorded z:<sensor>, in gauge
units: the goodness-of-fit test weighs the residuals against it. Extra columns are ignored;
missing joints or sensors are an error that names them.
"""
import csv
from dataclasses import dataclass
from io import StringIO
import math
import os
from typing import Optional

import numpy as np

from torque_calib_ros.core.atomic import write_atomic
from torque_calib_ros.core.errors import InputError

LOAD_COLUMNS = ('stamp', 'load_kg', 'load_com_x', 'load_com_y', 'load_com_z')


@dataclass
class Samples:
    stamp: np.ndarray      # (M,) s
    load_kg: np.ndarray    # (M,)
    load_com: np.ndarray   # (M, 3) in ee frame [m]
    positions: np.ndarray  # (M, joints) in the order asked for
    readings: np.ndarray   # (M, sensors) in the order asked for
    noise: Optional[np.ndarray] = None   # (M, sensors) one sigma of each reading, if known
    rows: Optional[np.ndarray] = None    # (M,) line in the file (header = 1); None: in order

    def __len__(self):
        return len(self.stamp)

    def subset(self, index):
        return Samples(self.stamp[index], self.load_kg[index], self.load_com[index],
                       self.positions[index], self.readings[index],
                       None if self.noise is None else self.noise[index],
                       self.file_rows()[index])

    def file_rows(self):
        return np.arange(2, len(self) + 2) if self.rows is None else self.rows


def header(joint_names, sensor_names, noise=False):
    return (list(LOAD_COLUMNS) + [f'q:{j}' for j in joint_names]
            + [f'z:{s}' for s in sensor_names] + (noise_header(sensor_names) if noise else []))


def noise_header(sensor_names):
    return [f's:{s}' for s in sensor_names]


def _number(text, row, column, path):
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise InputError(f'{path}: row {row}, column {column}: not a number: {text!r}') from None
    if not math.isfinite(value):
        raise InputError(f'{path}: row {row}, column {column}: {text} is not finite')
    return value


def read_samples(path, joint_names, sensor_names, loads=True):
    """
    Read the rows; joint and sensor columns come back in the given orders.

    With loads=False (estimation) the load columns may be missing and are not used.
    """
    try:
        with open(path, 'r', encoding='utf-8-sig', newline='') as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise InputError(f'cannot read samples {path}: {e.strerror}') from None
    except (csv.Error, UnicodeDecodeError) as e:
        raise InputError(f'{path}: not a CSV file ({e})') from None
    if not rows:
        raise InputError(f'{path}: empty file (expected a header line)')
    head = [h.strip() for h in rows[0]]
    repeated = sorted({h for h in head if head.count(h) > 1})
    if repeated:
        raise InputError(f'{path}: repeated columns {", ".join(repeated)}')
    where = {h: k for k, h in enumerate(head)}
    wanted_q = [f'q:{j}' for j in joint_names]
    wanted_z = [f'z:{s}' for s in sensor_names]
    required = ['stamp'] + (['load_kg'] if loads else []) + wanted_q + wanted_z
    missing = [c for c in required if c not in where]
    if missing:
        lockable = ' (a joint the data lack can be fixed with locked_joints in the sensor ' \
            'layout)' if any(c.startswith('q:') for c in missing) else ''
        raise InputError(f'{path}: missing columns {", ".join(missing)}{lockable}')
    wanted_s = noise_header(sensor_names) if loads else []
    present = [c in where for c in wanted_s]
    if any(present) and not all(present):
        lacking = [c for c, p in zip(wanted_s, present) if not p]
        raise InputError(f'{path}: noise columns for some sensors only (missing '
                         f'{", ".join(lacking)}): give s:<sensor> for all or none')
    if not all(present):
        wanted_s = []
    columns = list(LOAD_COLUMNS) + wanted_q + wanted_z + wanted_s
    numbered = [(r, row) for r, row in enumerate(rows[1:], start=2) if any(f.strip() for f in row)]
    table = np.zeros((len(numbered), len(columns)))
    for m, (r, row) in enumerate(numbered):
        if len(row) != len(head):
            raise InputError(f'{path}: row {r} has {len(row)} fields, the header has {len(head)}')
        for c, name in enumerate(columns):
            if name not in where or (not loads and name in LOAD_COLUMNS[1:]):
                continue   # optional columns default to 0
            table[m, c] = _number(row[where[name]], r, name, path)
        if table[m, 1] < 0:
            raise InputError(f'{path}: row {r}: load_kg {table[m, 1]} is negative')
        negative = [c for c, v in zip(wanted_s, table[m, len(columns) - len(wanted_s):]) if v < 0]
        if negative:
            raise InputError(f'{path}: row {r}, column {negative[0]}: noise is negative')
    nq, nz = len(joint_names), len(sensor_names)
    return Samples(table[:, 0], table[:, 1], table[:, 2:5], table[:, 5:5 + nq],
                   table[:, 5 + nq:5 + nq + nz],
                   table[:, 5 + nq + nz:] if wanted_s else None,
                   np.array([r for r, _ in numbered], dtype=int))


def format_row(stamp, load_kg, load_com, positions, readings, noise=()):
    values = [stamp, load_kg, *load_com, *positions, *readings, *noise]
    return [repr(float(v)) for v in values]


def write_samples(path, samples, joint_names, sensor_names, extra=None):
    """Write a whole samples file (atomically); `extra` maps more column names to values."""
    extra = extra or {}
    out = StringIO()
    w = csv.writer(out, lineterminator='\n')
    noise = samples.noise is not None
    w.writerow(header(joint_names, sensor_names, noise) + list(extra))
    for k in range(len(samples)):
        w.writerow(format_row(samples.stamp[k], samples.load_kg[k], samples.load_com[k],
                              samples.positions[k], samples.readings[k],
                              samples.noise[k] if noise else ())
                   + [repr(float(v[k])) for v in extra.values()])
    write_atomic(path, out.getvalue())


class SampleJournal:
    """
    Append-only samples file: each row is flushed and fsynced before append() returns.

    With noise=True a new journal gets the s:<sensor> noise columns; one written without
    them is resumed without them.
    """

    def __init__(self, path, joint_names, sensor_names, noise=False):
        self.path = os.fspath(path)
        self.columns = header(joint_names, sensor_names, noise=noise)
        self.joint_names, self.sensor_names = list(joint_names), list(sensor_names)
        if os.path.exists(self.path) and os.path.getsize(self.path) > 0:
            with open(self.path, 'r', encoding='utf-8', newline='') as f:
                first = [h.strip() for h in next(csv.reader(f), [])]
            if first in (header(joint_names, sensor_names),
                         header(joint_names, sensor_names, noise=True)):
                self.columns = first
            else:
                raise InputError(f'journal {self.path} was written for other joints or sensors')
            self._repair_tail()
        else:
            with open(self.path, 'w', encoding='utf-8', newline='') as f:
                csv.writer(f, lineterminator='\n').writerow(self.columns)
                f.flush()
                os.fsync(f.fileno())

    def _repair_tail(self):
        """Drop a half-written last line left by a crash during append."""
        with open(self.path, 'rb+') as f:
            data = f.read()
            if data and not data.endswith(b'\n'):
                f.truncate(data.rfind(b'\n') + 1)

    @property
    def has_noise(self):
        return len(self.columns) > len(header(self.joint_names, self.sensor_names))

    def append(self, stamp, load_kg, load_com, positions, readings, noise=None):
        if self.has_noise and noise is None:
            raise InputError(f'journal {self.path} has noise columns: a row needs its noise')
        with open(self.path, 'a', encoding='utf-8', newline='') as f:
            csv.writer(f, lineterminator='\n').writerow(format_row(
                stamp, load_kg, load_com, positions, readings,
                noise if self.has_noise else ()))
            f.flush()
            os.fsync(f.fileno())

    def read(self):
        return read_samples(self.path, self.joint_names, self.sensor_names)
