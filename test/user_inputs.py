"""
Inputs built the way users build them, not only the simulator's smooth trajectories.

- independent static poses in one file, one per row, stamped 10 ms apart (a capture tool or
  a spreadsheet): consecutive rows are different poses;
- a stream that jumps between held poses (a rig or driver that holds a pose and reports the
  next one), JointState velocities zero, which is true while held;
- two smooth recordings joined (stamps continuous, one jump in position);
each with noisy gauges of a truth arm and the true wrench, and optionally a gauge fault.
"""
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.files.samples import Samples, write_samples
from torque_calib_ros.sim import motion
from torque_calib_ros.sim.truth import random_positions, random_wrenches
from torque_calib_ros.tools.validation import TRUTH_COLUMNS

# Poses of the held-pose streams: a working region (+-0.4 rad about this pose), as a rig
# holding poses around its task would; jumps between them are tenths of a radian.
CENTRE = np.array([0.3, -1.2, 1.4, -0.9, 1.1, 0.4])
SPREAD = 0.4


@dataclass
class Stream:
    """A recorded input: stamps, joint states (positions, velocities), gauges, truth."""

    stamps: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray     # None: the joint states carry none
    readings: np.ndarray
    wrenches: np.ndarray       # the true wrench ON the tool, ee axes

    def samples(self, with_velocities=True):
        n = len(self.stamps)
        v = self.velocities if with_velocities else None
        return Samples(self.stamps, np.zeros(n), np.zeros((n, 3)), self.positions,
                       self.readings, velocities=v)

    def write(self, path, robot, sensor_names, with_velocities=True):
        write_samples(path, self.samples(with_velocities), robot.joint_names, sensor_names,
                      extra={c: self.wrenches[:, k] for k, c in enumerate(TRUTH_COLUMNS)})
        return path


def _gauges(arm, positions, wrenches, rng, velocities=None, accelerations=None, fault=None,
            stamps=None):
    rows = []
    for k, (q, w) in enumerate(zip(positions, wrenches)):
        z = arm.readings(q, wrench_ee=w, rng=rng,
                         velocities=None if velocities is None else velocities[k],
                         accelerations=None if accelerations is None else accelerations[k])
        rows.append(z if fault is None else fault.apply(stamps[k], z))
    return np.array(rows)


def independent_poses(arm, count, rng, dt=0.01, max_force=5.0):
    """Make a file of independent static poses, one per row, stamps dt apart."""
    positions = random_positions(arm.robot, count, rng)
    wrenches = random_wrenches(count, rng, max_force=max_force)
    stamps = np.arange(count) * dt
    return Stream(stamps, positions, None, _gauges(arm, positions, wrenches, rng), wrenches)


def held_poses(arm, poses, hold, rate, rng, max_force=5.0, fault=None, t0=0.0):
    """Make a stream at `rate` that holds each of `poses` random poses for `hold` samples."""
    n = poses * hold
    stamps = t0 + np.arange(n) / rate
    centres = CENTRE + rng.uniform(-SPREAD, SPREAD, (poses, len(CENTRE)))
    positions = np.repeat(centres, hold, axis=0)
    wrenches = np.repeat(random_wrenches(poses, rng, max_force=max_force), hold, axis=0)
    readings = _gauges(arm, positions, wrenches, rng, fault=fault, stamps=stamps)
    return Stream(stamps, positions, np.zeros_like(positions), readings, wrenches)


def joined_runs(arm, seconds, rate, rng, peak_speed=0.5):
    """Two smooth recordings of `seconds` each joined: continuous stamps, one pose jump."""
    parts = []
    for _ in range(2):
        t = np.arange(int(seconds * rate)) / rate
        q, v, a = motion.sinusoids(arm.robot, t, peak_speed, rng)
        w = motion.pushes(t, rng)
        parts.append((q, v, a, w))
    q, v, a, w = (np.concatenate([p[k] for p in parts]) for k in range(4))
    stamps = np.arange(len(q)) / rate
    return Stream(stamps, q, v, _gauges(arm, q, w, rng, v, a), w)


def force_rms(estimated, truth, rows=slice(None)):
    """Force RMS error [N] of (N, 6) estimates against the truth, over `rows`."""
    error = np.asarray(estimated)[rows, :3] - np.asarray(truth)[rows, :3]
    return float(np.sqrt(np.mean(error**2)))
