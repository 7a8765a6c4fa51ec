"""
A run of the arm moving, recorded for identification: a samples CSV written as it comes.

The calibrate node's ~/record_excitation writes each paired gauge sample (stamp, joint
positions and velocities, gauges) here; ~/identify_dynamics and the identify command read
it back as any samples file and identify it by identify_recording. Rows are flushed to the
disk every FLUSH_PERIOD seconds of the run (not each row: at 1 kHz that would be a
thousand fsyncs a second), so a crash loses at most that much of it.
"""
import csv
import os

from torque_calib_ros.core.files.digest import file_sha256
from torque_calib_ros.core.files.samples import header
from torque_calib_ros.core.identification.model_terms import identify_dynamics
from torque_calib_ros.core.identification.recorded_run import run_of
from torque_calib_ros.core.model.joint_motion import DEFAULT_BANDWIDTH

FLUSH_PERIOD = 0.5   # s of recording
# Beside the calibrate node's output_file (core/files/journal.py beside_output): the run,
# and the calibration identified from it.
RUN_SUFFIX = '.excitation.csv'
DYNAMICS_SUFFIX = '.dynamics.yaml'


def run_data(path, stamps, motion_text):
    """Return what a run came from, as an identification records it."""
    return {'file': os.path.basename(os.path.normpath(path)), 'sha256': file_sha256(path),
            'seconds': round(float(stamps[-1] - stamps[0]), 6), 'motion': motion_text}


def identify_recording(robot, calibration, samples, source, bandwidth=DEFAULT_BANDWIDTH,
                       terms=None, stage=None, validate=None, force=False, workers=1):
    """
    Identify the dynamics of a recorded run (Samples read from `source`, a file or a bag).

    The one path from a recording to an identification, for the identify command and the
    calibrate node: its joint motion as estimate takes it, what it came from, the fit.
    validate: (Samples, source) of a second run to report on, or None; force: write a run
    that does not excite the dynamics, with a warning; workers: processes for the fits
    (core/forked.py). -> (Identification, FileMotion).
    """
    moving, motion = run_of(samples, robot, bandwidth, source)
    second = None
    if validate is not None:
        other, where = validate
        run, other_motion = run_of(other, robot, bandwidth, where)
        second = (run, run_data(where, other.stamp, other_motion.text))
    result = identify_dynamics(robot, calibration, moving, terms=terms,
                               data=run_data(source, samples.stamp, motion.text), stage=stage,
                               validate=second, force=force, workers=workers)
    return result, motion


class RunRecorder:
    """
    Append the rows of a run to a new samples CSV (an old one is replaced).

    The v: columns are written when the first row has joint velocities (a driver that
    publishes none gives a file without them: estimate and identify differentiate).
    """

    def __init__(self, path, joint_names, sensor_names):
        self.path = os.fspath(path)
        self.rows = 0
        self.joint_names, self.sensor_names = joint_names, sensor_names
        self._file = self._writer = self._flushed = None
        self.velocities = None

    def add(self, stamp, positions, velocities, readings):
        if self._file is None:
            self.velocities = velocities is not None
            self._file = open(self.path, 'w', encoding='utf-8', newline='')
            self._writer = csv.writer(self._file, lineterminator='\n')
            self._writer.writerow(header(self.joint_names, self.sensor_names,
                                         velocities=self.velocities))
        if self.velocities and velocities is None:
            return False          # a row without what the file's columns need
        self._writer.writerow([repr(float(stamp)), '0.0', '0.0', '0.0', '0.0',
                               *(repr(float(v)) for v in positions),
                               *(repr(float(v)) for v in (velocities if self.velocities
                                                          else ())),
                               *(repr(float(v)) for v in readings)])
        self.rows += 1
        if self._flushed is None or stamp - self._flushed >= FLUSH_PERIOD:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._flushed = stamp
        return True

    def close(self):
        if self._file is not None and not self._file.closed:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
