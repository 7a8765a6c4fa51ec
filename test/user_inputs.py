"""
Inputs built the way users build them, not only the simulator's smooth trajectories.

- independent static poses in one file, one per row, stamped 10 ms apart (a capture tool or
  a spreadsheet): consecutive rows are different poses;
- a stream that jumps between held poses (a rig or driver that holds a pose and reports the
  next one), JointState velocities zero, which is true while held;
- two smooth recordings joined (stamps continuous, one jump in position);
each with noisy gauges of a truth arm and the true wrench, and optionally a gauge fault.

And a moving arm's /joint_states as drivers send them (driver_messages): some messages
without velocities (a second publisher, a driver that leaves them out), stamps repeated
(a read that missed the new cycle), a gripper publishing its own joint at its own rate,
continuous joints wrapped to (-pi, pi].
"""
from dataclasses import dataclass
from types import SimpleNamespace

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


def smooth_run(arm, seconds, rate, rng, peak_speed=1.0, centre=None):
    """
    One smooth recording of a moving arm: every joint swaying, the tool pushed.

    centre: where some joints sway about (NaN: the random centre), e.g. a continuous
    joint about pi, through its wrap.
    """
    t = np.arange(int(seconds * rate)) / rate
    q, v, a = motion.sinusoids(arm.robot, t, peak_speed, rng)
    if centre is not None:
        shift = np.where(np.isnan(centre), 0.0, np.asarray(centre) - q.mean(axis=0))
        q = q + shift
    w = motion.pushes(t, rng)
    return Stream(t, q, v, _gauges(arm, q, w, rng, v, a), w)


def wrapped(positions, wraps):
    """Positions as a driver reports continuous joints: wrapped to [-pi, pi)."""
    out = np.array(positions, dtype=float)
    out[:, wraps] = np.mod(out[:, wraps] + np.pi, 2.0 * np.pi) - np.pi
    return out


def joint_state_message(names, positions, velocities=(), stamp=None):
    """Make a sensor_msgs/JointState as the readers see it (names, arrays, stamp)."""
    return SimpleNamespace(name=list(names), position=list(positions),
                           velocity=list(velocities), effort=[], stamp=stamp)


def driver_messages(stream, joint_names, no_velocity_every=0, repeat_stamp_every=0,
                    gripper_rate=0.0, wraps=None, with_velocities=True):
    """
    Give a stream's ticks as a driver publishes them: [(kind, stamp, message or readings)].

    no_velocity_every: every k-th joint state has no velocity array; repeat_stamp_every:
    every k-th repeats the stamp of the one before (its positions are the new ones);
    gripper_rate: a second publisher of a joint the arm model leaves out ('gripper_finger',
    no velocities) at that rate; wraps: joints reported wrapped to (-pi, pi]. The gauge
    message of every tick carries the tick's true stamp.
    """
    positions = stream.positions if wraps is None else wrapped(stream.positions, wraps)
    out, next_gripper = [], 0.0
    for k, t in enumerate(stream.stamps):
        if gripper_rate and t >= next_gripper:
            out.append(('joint_state', t, joint_state_message(['gripper_finger'], [0.02])))
            next_gripper += 1.0 / gripper_rate
        stamp = stream.stamps[k - 1] if repeat_stamp_every and k and \
            k % repeat_stamp_every == 0 else t
        velocities = () if not with_velocities or (
            no_velocity_every and k % no_velocity_every == no_velocity_every - 1) \
            else stream.velocities[k]
        out.append(('joint_state', float(stamp),
                    joint_state_message(joint_names, positions[k], velocities)))
        out.append(('gauge', float(t), stream.readings[k]))
    return out
