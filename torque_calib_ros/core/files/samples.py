"""
Samples CSV: the calibration data, and the calibrate node's crash-safe journal.

Header: stamp,load_kg,load_com_x,load_com_y,load_com_z,q:<joint>...[,v:<joint>...[,a:<joint>...]],
z:<sensor>...[,s:<sensor>...]
One row per averaged static sample, or per tick of a recorded motion. load_kg is the known
weight at the tool (0 = unloaded), load_com_* its centre of mass in ee_frame [m] (optional
columns, default 0). v:<joint> and a:<joint> (optional, all joints or none; a: only with v:)
are the joint velocities [rad/s or m/s] and accelerations of a moving arm. s:<sensor>
(optional, all sensors or none) is the one-sigma noise of the recorded z:<sensor>, in gauge
units: the goodness-of-fit test weighs the residuals against it. Extra columns are ignored;
missing joints or sensors are an error that names them.
"""
import csv
from dataclasses import dataclass
from io import StringIO
import math
import os
import re
from typing import Optional

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.atomic import write_atomic

LOAD_COLUMNS = ('stamp', 'load_kg', 'load_com_x', 'load_com_y', 'load_com_z')
_FORMAT_BLOCK = 4096   # rows
# The characters str.isspace() takes for white space among the ASCII ones.
_ASCII_WHITE = re.compile(rb'[ \t\n\r\x0b\x0c\x1c-\x1f]*')


@dataclass
class Samples:
    stamp: np.ndarray      # (M,) s
    load_kg: np.ndarray    # (M,)
    load_com: np.ndarray   # (M, 3) in ee frame [m]
    positions: np.ndarray  # (M, joints) in the order asked for
    readings: np.ndarray   # (M, sensors) in the order asked for
    noise: Optional[np.ndarray] = None   # (M, sensors) one sigma of each reading, if known
    rows: Optional[np.ndarray] = None    # (M,) line in the file (header = 1); None: in order
    velocities: Optional[np.ndarray] = None      # (M, joints) v:<joint> columns, if given
    accelerations: Optional[np.ndarray] = None   # (M, joints) a:<joint> columns, if given
    extra: Optional[dict] = None   # more columns asked of read_samples: name -> (M,)

    def __len__(self):
        return len(self.stamp)

    def subset(self, index):
        def part(values):
            return None if values is None else values[index]
        return Samples(self.stamp[index], self.load_kg[index], self.load_com[index],
                       self.positions[index], self.readings[index], part(self.noise),
                       self.file_rows()[index], part(self.velocities), part(self.accelerations),
                       None if self.extra is None else {k: v[index]
                                                        for k, v in self.extra.items()})

    def file_rows(self):
        return np.arange(2, len(self) + 2) if self.rows is None else self.rows


def header(joint_names, sensor_names, noise=False, velocities=False, accelerations=False):
    return (list(LOAD_COLUMNS) + [f'q:{j}' for j in joint_names]
            + ([f'v:{j}' for j in joint_names] if velocities else [])
            + ([f'a:{j}' for j in joint_names] if accelerations else [])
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


def _motion_columns(path, head, joint_names):
    """Return the v: and a: columns to read: all joints or none, a: only with v:."""
    wanted = []
    for prefix, what in (('v', 'velocity'), ('a', 'acceleration')):
        given = [h for h in head if h.startswith(prefix + ':')]
        for h in given:
            if 'q:' + h[2:] not in head:
                raise InputError(f'{path}: column {h}: no joint {h[2:]!r} (no q:{h[2:]} '
                                 'column)')
        names = [f'{prefix}:{j}' for j in joint_names]
        lacking = [c for c in names if c not in head]
        if given and lacking:
            raise InputError(f'{path}: joint {what} columns for some joints only (missing '
                             f'{", ".join(lacking)}): give {prefix}:<joint> for all or none')
        wanted.append(names if given else [])
    if wanted[1] and not wanted[0]:
        raise InputError(f'{path}: a:<joint> columns without v:<joint>: accelerations need '
                         'the velocities they go with')
    return wanted


def _read_text(path):
    try:
        with open(path, 'r', encoding='utf-8-sig', newline='') as f:
            return f.read()
    except OSError as e:
        raise InputError(f'cannot read samples {path}: {e.strerror}') from None
    except UnicodeDecodeError as e:
        raise InputError(f'{path}: not a CSV file ({e})') from None


def _read_bytes(path):
    try:
        with open(path, 'rb') as f:
            return f.read()
    except OSError as e:
        raise InputError(f'cannot read samples {path}: {e.strerror}') from None


def _header_line(path, data):
    """
    Return the text of the first line of the file's bytes, None if it is all white space.

    An ASCII file is its own text and is not decoded (60 MB at 100 000 rows); any other is
    decoded whole, which says where it is not UTF-8.
    """
    if data.isascii():
        return None if _ASCII_WHITE.fullmatch(data) else data[:data.find(b'\n')].decode()
    text = _read_text(path)
    return None if not text or text.isspace() else text[:text.find('\n')]


def _parse_rows(path, head, columns, read):
    """
    Check every row (the error names its row and column) and return (table, file rows).

    columns not in `read` stay 0.
    """
    where = {h: k for k, h in enumerate(head)}
    try:
        rows = list(csv.reader(StringIO(_read_text(path))))[1:]
    except csv.Error as e:
        raise InputError(f'{path}: not a CSV file ({e})') from None
    numbered = [(r, row) for r, row in enumerate(rows, start=2) if any(f.strip() for f in row)]
    table = np.zeros((len(numbered), len(columns)))
    for m, (r, row) in enumerate(numbered):
        if len(row) != len(head):
            raise InputError(f'{path}: row {r} has {len(row)} fields, the header has {len(head)}')
        for c, name in enumerate(columns):
            if name in read:
                table[m, c] = _number(row[where[name]], r, name, path)
    return table, np.array([r for r, _ in numbered], dtype=int)


def _plain(data):
    """
    Say whether pyarrow's reader may take the file: no quotes, no line ends but LF and CR LF.

    It reads quoted fields and lone CR line ends otherwise than csv.reader does. The bytes
    tell as the text would: in UTF-8 no other character has an ASCII byte.
    """
    return b'"' not in data and (b'\r' not in data or data.count(b'\r') == data.count(b'\r\n'))


def _parse_fast(path, head, columns, read):
    """
    Return the table as _parse_rows does, by pyarrow's reader; None if the file needs the rows.

    None too without pyarrow.

    Plain files only (see _plain) whose every line has the header's fields (no blank line)
    and every value read is a finite number: any other is left to _parse_rows, which says
    what is wrong where. pyarrow's numbers are correctly rounded, as float()'s are.
    """
    # Imported here: the nodes import this module to append to their journal, and pyarrow is
    # 0.1 s and 30 MB of it. Optional: a ROS install (colcon and rosdep) has none, there being
    # no rosdep key for it; csv.reader and float() then give the same numbers, a few times
    # slower (test_samples.py compares the two bit for bit).
    try:
        import pyarrow as pa
        import pyarrow.csv as pc
    except ImportError:
        return None
    names = [str(k) for k in range(len(head))]
    used = sorted({names[head.index(c)] for c in read})
    try:
        # From the file, not from bytes in memory: it reads a block at a time, so that the
        # whole file is never held with its columns (60 MB less at 100 000 rows).
        parsed = pc.read_csv(path, read_options=pc.ReadOptions(column_names=names, skip_rows=1),
                             parse_options=pc.ParseOptions(ignore_empty_lines=False),
                             convert_options=pc.ConvertOptions(
                                 include_columns=used, column_types=dict.fromkeys(used,
                                                                                  pa.float64()),
                                 null_values=[], strings_can_be_null=False))
    except pa.ArrowInvalid:
        return None
    table = np.zeros((parsed.num_rows, len(columns)))
    for c, name in enumerate(columns):
        if name in read:
            table[:, c] = parsed.column(names[head.index(name)]).to_numpy()
    del parsed
    # pyarrow's allocator keeps what it freed (the file's blocks and its columns, 60 MB at
    # 100 000 rows of 37 columns) for its next use: there is none, so give it back.
    pa.default_memory_pool().release_unused()
    if not np.isfinite(table).all():
        return None
    return table, np.arange(2, len(table) + 2)


def read_samples(path, joint_names, sensor_names, loads=True, extra=()):
    """
    Read the rows; joint and sensor columns come back in the given orders.

    With loads=False (estimation) the load columns may be missing and are not used.
    `extra`: more columns, read into Samples.extra when the file has them all.
    """
    data = _read_bytes(path)
    line = _header_line(path, data)
    if line is None:
        raise InputError(f'{path}: empty file (expected a header line)')
    try:
        head = [h.strip() for h in next(csv.reader([line]))]
    except csv.Error as e:
        raise InputError(f'{path}: not a CSV file ({e})') from None
    repeated = sorted({h for h in head if head.count(h) > 1})
    if repeated:
        raise InputError(f'{path}: repeated columns {", ".join(repeated)}')
    wanted_q = [f'q:{j}' for j in joint_names]
    wanted_z = [f'z:{s}' for s in sensor_names]
    required = ['stamp'] + (['load_kg'] if loads else []) + wanted_q + wanted_z
    missing = [c for c in required if c not in head]
    if missing:
        lockable = ' (a joint the data lack can be fixed with locked_joints in the sensor ' \
            'layout)' if any(c.startswith('q:') for c in missing) else ''
        raise InputError(f'{path}: missing columns {", ".join(missing)}{lockable}')
    wanted_v, wanted_a = _motion_columns(path, head, joint_names)
    wanted_s = noise_header(sensor_names) if loads else []
    present = [c in head for c in wanted_s]
    if any(present) and not all(present):
        lacking = [c for c, p in zip(wanted_s, present) if not p]
        raise InputError(f'{path}: noise columns for some sensors only (missing '
                         f'{", ".join(lacking)}): give s:<sensor> for all or none')
    if not all(present):
        wanted_s = []
    wanted_x = list(extra) if all(c in head for c in extra) else []
    groups = [list(LOAD_COLUMNS), wanted_q, wanted_v, wanted_a, wanted_z, wanted_s, wanted_x]
    columns = [c for g in groups for c in g]
    # Optional columns the file lacks, and the load columns in estimation, stay 0.
    read = {c for c in columns if c in head and (loads or c not in LOAD_COLUMNS[1:])}
    plain = _plain(data)
    del data   # the readers below read the file again, so that it is not held twice
    table, rows = ((plain and _parse_fast(path, head, columns, read))
                   or _parse_rows(path, head, columns, read))
    parts, at = [], 0
    for g in groups:
        parts.append(table[:, at:at + len(g)])
        at += len(g)
    load, q, v, a, z, s, x = parts
    negative = np.flatnonzero(load[:, 1] < 0)
    if negative.size:
        raise InputError(f'{path}: row {rows[negative[0]]}: load_kg {load[negative[0], 1]} is '
                         'negative')
    if wanted_s and (s < 0).any():
        m, k = np.argwhere(s < 0)[0]
        raise InputError(f'{path}: row {rows[m]}, column {wanted_s[k]}: noise is negative')
    return Samples(load[:, 0], load[:, 1], load[:, 2:5], q, z, s if wanted_s else None, rows,
                   v if wanted_v else None, a if wanted_a else None,
                   {c: x[:, k] for k, c in enumerate(wanted_x)} if wanted_x else None)


def format_row(stamp, load_kg, load_com, positions, readings, noise=()):
    values = [stamp, load_kg, *load_com, *positions, *readings, *noise]
    return [repr(float(v)) for v in values]


def write_samples(path, samples, joint_names, sensor_names, extra=None):
    """Write a whole samples file (atomically); `extra` maps more column names to values."""
    extra = extra or {}
    noise = samples.noise is not None
    motion = [m for m in (samples.velocities, samples.accelerations) if m is not None]
    columns = [samples.stamp[:, None], samples.load_kg[:, None], samples.load_com,
               samples.positions, *motion, samples.readings,
               *([samples.noise] if noise else []),
               *(np.asarray(v, dtype=float)[:, None] for v in extra.values())]
    table = np.hstack([np.asarray(c, dtype=float) for c in columns])
    head = header(joint_names, sensor_names, noise, samples.velocities is not None,
                  samples.accelerations is not None) + list(extra)
    write_atomic(path, format_blocks(head, table, ['%r'] * len(head)))


def format_table(head, table, formats):
    """CSV text of a header and an (M, columns) table, one %-format a column."""
    return ''.join(format_blocks(head, table, formats))


def format_blocks(head, table, formats):
    """Yield format_table's text a block of rows at a time, for write_atomic to write."""
    line = ','.join(formats) + '\n'
    yield ','.join(head) + '\n'
    # Python floats: %r of a float is its repr, the shortest text that reads back the same.
    # A block at a time, so that the Python floats of the whole table never exist at once;
    # one % over a block's lines, not one a row: 15 % less time at 100 000 rows.
    for k in range(0, len(table), _FORMAT_BLOCK):
        block = table[k:k + _FORMAT_BLOCK]
        yield (line * len(block)) % tuple(block.ravel().tolist())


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
