"""
The calibrate node's samples journal: where it lives, resuming it, starting over.

The rows are raw measurements (joint positions, gauges, the load in force), so a journal
stays valid for the same joints and sensors even if the URDF's numbers are corrected; the
core's SampleJournal refuses one written for other joints or sensors. What the rows do not
say, the gravity vector they were taken under (the mount), sits beside them in
<journal>.meta.yaml; resuming under another gravity is refused.
"""
import datetime
import os

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.atomic import write_atomic
from torque_calib_ros.core.files.samples import SampleJournal
from torque_calib_ros.core.model.layout import load_yaml
import yaml

JOURNAL_SUFFIX = '.samples.csv'
META_SUFFIX = '.meta.yaml'
# Samples taken back by the operator (~/drop_last) go here, never deleted.
DROPPED_SUFFIX = '.dropped.csv'
GRAVITY_TOLERANCE = 1e-6   # m/s^2


def beside_output(output_file, suffix):
    """Where a file of the calibrate node goes by default: beside output_file, <output><suffix>."""
    stem, _ = os.path.splitext(output_file)
    return stem + suffix


def kept_name(path, now=None):
    """Return a free name for an old journal: the timestamp goes before the extension."""
    now = now or datetime.datetime.now()
    stem, ext = os.path.splitext(path)
    base = f'{stem}.{now.strftime("%Y%m%d-%H%M%S")}'
    candidate, k = base + ext, 1
    while os.path.exists(candidate):
        candidate, k = f'{base}-{k}{ext}', k + 1
    return candidate


class CalibrationJournal:
    """Append-only samples file plus the readings so far (for the progress line)."""

    def __init__(self, journal_file, output_file, robot, layout, noise=False):
        self.path = journal_file or beside_output(output_file, JOURNAL_SUFFIX)
        self.noise = noise   # record the s:<sensor> columns in a new journal
        self.joint_names, self.sensor_names = robot.joint_names, layout.names
        self.gravity = [float(g) for g in robot.gravity]
        self._open()

    def _check_gravity(self):
        meta_path = self.path + META_SUFFIX
        if self._rows and os.path.exists(meta_path):
            meta = load_yaml(meta_path)
            recorded = meta.get('gravity') if isinstance(meta, dict) else None
            if not isinstance(recorded, list) or len(recorded) != 3:
                raise InputError(f'{meta_path}: no gravity vector; move the journal away')
            if not np.allclose(recorded, self.gravity, rtol=0.0, atol=GRAVITY_TOLERANCE):
                raise InputError(f'journal {self.path} was recorded with gravity {recorded}, '
                                 f'this node has {self.gravity}: set the gravity parameter to '
                                 "the journal's, or move the journal away")
        write_atomic(meta_path, yaml.safe_dump({'gravity': self.gravity}))

    def _open(self):
        try:
            self.journal = SampleJournal(self.path, self.joint_names, self.sensor_names,
                                         self.noise)
            samples = self.journal.read()
        except InputError as e:
            raise InputError(f'{e}; it is left as it is: move it away or set journal_file '
                             'to another path') from None
        except OSError as e:
            raise InputError(f'cannot open journal {self.path}: {e.strerror}') from None
        self._rows = [(samples.stamp[k], samples.load_kg[k], samples.load_com[k],
                       samples.positions[k], samples.readings[k]) for k in range(len(samples))]
        self._check_gravity()

    def rows(self):
        return list(self._rows)

    def readings(self):
        return np.array([r[4] for r in self._rows])

    def append(self, stamp, load_kg, load_com, positions, readings, noise=None):
        self.journal.append(stamp, load_kg, load_com, positions, readings, noise)
        self._rows.append((stamp, load_kg, np.asarray(load_com), np.asarray(positions),
                           np.asarray(readings)))

    def read(self):
        return self.journal.read()

    def drop_last(self):
        """
        Move the last sample to <journal>.dropped.csv; -> its (load_kg, samples left).

        The side file is written first, so a crash in between leaves the sample in both
        files, never in neither. None when the journal has no sample.
        """
        if not self._rows:
            return None
        with open(self.path, 'r', encoding='utf-8', newline='') as f:
            lines = f.read().splitlines(keepends=True)
        last = max(k for k, line in enumerate(lines) if line.strip())
        side = self.path + DROPPED_SUFFIX
        if os.path.exists(side):
            with open(side, 'r', encoding='utf-8', newline='') as f:
                kept = f.read()
        else:
            kept = lines[0]
        write_atomic(side, kept + lines[last].rstrip('\r\n') + '\n')
        write_atomic(self.path, ''.join(lines[:last] + lines[last + 1:]))
        load_kg = float(self._rows.pop()[1])
        return load_kg, len(self._rows)

    def start_over(self):
        """Keep the old journal under a timestamped name; None when it had no rows."""
        kept = None
        if self._rows:
            kept = kept_name(self.path)
            os.rename(self.path, kept)
            os.rename(self.path + META_SUFFIX, kept + META_SUFFIX)
        else:
            os.unlink(self.path)
        self._open()
        return kept
