"""
Where a stream of joint states is one motion: segments, split at time gaps and jumps.

A user's joint states are not always one smooth recording: a file of independent static
poses stamped a few ms apart, a driver or rig that holds a pose and then reports the next
one, two recordings joined, a driver that restarts. A position step larger than any joint
can make in the time between two stamps is a discontinuity, never motion: differentiated,
a 1 rad step in 10 ms is 10^4 rad/s^2. So the stream is split into segments, and nothing
(velocity, acceleration, a still period, the fault monitor's noise) is carried across a
split. This module is the one place that decides it, for the nodes and the files alike:
`Segmenter` for a stream, `segment_starts` for a recording (the same rule; a test checks
the one against the other).

Between consecutive joint states (the previous one: the last whose stamp did not go back):
- the stamp goes back: the state is ignored (a reordered message);
- the stamps are more than MAX_GAP apart: a gap, a new segment;
- some joint moved more than SPEED_MARGIN x its speed limit x dt + STEP_TOLERANCE (with
  dt = 0 any step beyond the tolerance): a jump, a new segment;
- the same stamp and no jump: a duplicate, ignored;
- the same positions and the same non-zero velocities at a later stamp: a driver's stale
  read (a real Panda log at 1 kHz has about 6 % of them), ignored and counted; the state it
  repeats stays the one the next is compared with;
- otherwise the same segment.
"""
from dataclasses import dataclass
import math

import numpy as np

from torque_calib_ros.core.compiled import kernel

# A gap longer than this is a restart, not a step: the filters start again.
MAX_GAP = 0.5   # s
# A joint with no usable URDF velocity limit is taken to move at most this fast.
DEFAULT_SPEED_LIMIT = 10.0   # rad/s or m/s
# Controllers track their limits with some overshoot, and stamps jitter: a step counts as
# motion up to this multiple of the limit times the interval.
SPEED_MARGIN = 2.0
# Steps below this are never a jump (encoder noise, rounding of interpolated states).
STEP_TOLERANCE = 1e-3   # rad or m


@dataclass(frozen=True)
class SegmentRule:
    """What a joint can do between two stamps: its speed limit, and whether it wraps."""

    speed_limits: np.ndarray   # (n,) rad/s or m/s
    wraps: np.ndarray          # (n,) bool: continuous joints, positions taken modulo 2 pi

    @classmethod
    def of(cls, robot):
        """Take the robot's URDF velocity limits (DEFAULT_SPEED_LIMIT where it gives none)."""
        return cls(robot.speed_limits(DEFAULT_SPEED_LIMIT), robot.continuous_joints())

    @classmethod
    def default(cls, joints):
        return cls(np.full(joints, DEFAULT_SPEED_LIMIT), np.zeros(joints, dtype=bool))


# What a joint state is to its segment.
SAME, START, IGNORED = 0, 1, 2
# Why a segment starts, or why a state is ignored, between two consecutive states.
_NEXT, _GAP, _JUMP, _DUPLICATE = 0, 1, 2, 3
_ROLE = np.array([SAME, START, START, IGNORED], dtype=np.int8)
_TURN = 2.0 * math.pi


@kernel
def pair_kind(dt, positions, previous, speed_limits, wraps):
    """
    One consecutive pair of joint states (dt >= 0) -> _NEXT, _GAP, _JUMP or _DUPLICATE.

    A jump: some joint moved more than SPEED_MARGIN x its limit x dt + STEP_TOLERANCE; a
    continuous joint's reading wraps at +-pi, so its step is the short way round. The
    stream's decision (Segmenter) and the recordings' (pair_kinds) alike.
    """
    if dt > MAX_GAP:
        return _GAP
    for j in range(len(positions)):
        step = abs(positions[j] - previous[j])
        if wraps[j]:
            wrapped = step % _TURN
            step = wrapped if wrapped < _TURN - wrapped else _TURN - wrapped
        if step > SPEED_MARGIN * (dt * speed_limits[j]) + STEP_TOLERANCE:
            return _JUMP
    return _DUPLICATE if dt == 0.0 else _NEXT


@kernel
def pair_kinds(stamps, positions, speed_limits, wraps, kinds):
    """pair_kind of each consecutive pair of rows into kinds (K - 1,)."""
    for k in range(len(kinds)):
        kinds[k] = pair_kind(stamps[k + 1] - stamps[k], positions[k + 1], positions[k],
                             speed_limits, wraps)


@kernel
def stale(dt, positions, previous_positions, velocities, previous_velocities):
    """Whether a later stamp (dt > 0) repeats the positions and non-zero velocities exactly."""
    if not dt > 0.0:
        return False
    moving = False
    for j in range(len(positions)):
        if (positions[j] != previous_positions[j]
                or velocities[j] != previous_velocities[j]):
            return False
        moving = moving or velocities[j] != 0.0
    return moving


@kernel
def stale_pairs(stamps, positions, velocities, repeats):
    """Whether each consecutive pair of rows is stale (see stale) into repeats (K - 1,)."""
    for k in range(len(repeats)):
        repeats[k] = stale(stamps[k + 1] - stamps[k], positions[k + 1], positions[k],
                           velocities[k + 1], velocities[k])


class Segmenter:
    """The segment of each joint state of a stream, as it comes (see the module)."""

    def __init__(self, rule):
        self.rule = rule
        self._stamp = None
        self._positions = None
        self._velocities = None
        self.segment = -1          # the current segment's number, from 0
        self.jumps = self.gaps = self.stale = 0
        self.last_role = None      # what the last joint state was to its segment

    def update(self, stamp, positions, velocities=None):
        """-> START (a new segment begins here), SAME, or IGNORED (back, duplicate, stale)."""
        self.last_role = role = self._role(stamp, np.asarray(positions, dtype=float),
                                           None if velocities is None
                                           else np.asarray(velocities, dtype=float))
        if role == START:
            self.segment += 1
        return role

    def _role(self, stamp, positions, velocities):
        if self._stamp is None:
            self._stamp, self._positions, self._velocities = stamp, positions, velocities
            return START
        dt = stamp - self._stamp
        if dt < 0.0:
            return IGNORED
        if velocities is not None and self._velocities is not None and stale(
                dt, positions, self._positions, velocities, self._velocities):
            self.stale += 1
            return IGNORED
        kind = pair_kind(dt, positions, self._positions, self.rule.speed_limits,
                         self.rule.wraps)
        self._stamp, self._positions, self._velocities = stamp, positions, velocities
        self.gaps += kind == _GAP
        self.jumps += kind == _JUMP
        return int(_ROLE[kind])


@dataclass
class Segmentation:
    """The segments of a recording, row by row."""

    role: np.ndarray      # (N,) SAME, START or IGNORED, as Segmenter.update gives them
    segment: np.ndarray   # (N,) the segment of each row (an ignored row: the current one)
    jumps: int
    gaps: int
    stale: int = 0        # ignored rows that repeat the driver's last state (of `ignored`)

    @property
    def count(self):
        return int(self.segment[-1]) + 1 if len(self.segment) else 0

    def single(self):
        """How many segments hold one row that advances the stream (no neighbour: static)."""
        sizes = np.bincount(self.segment[self.role != IGNORED], minlength=self.count)
        return int(np.sum(sizes == 1))

    def text(self):
        """One line for the user: what was found in the stamps and positions."""
        parts = [f'{self.count} segment{"s" if self.count != 1 else ""}']
        if self.jumps:
            parts.append(f'{self.jumps} position jump{"s" if self.jumps != 1 else ""} '
                         "beyond the joints' speed limits")
        if self.gaps:
            parts.append(f'{self.gaps} time gap{"s" if self.gaps != 1 else ""} over '
                         f'{MAX_GAP:g} s')
        if self.stale:
            parts.append(f'{self.stale} stale row{"s" if self.stale != 1 else ""} (the '
                         'driver repeated its last state with a later stamp) dropped')
        ignored = int(np.sum(self.role == IGNORED)) - self.stale
        if ignored:
            parts.append(f'{ignored} row{"s" if ignored != 1 else ""} repeating or going back '
                         'in time')
        return ', '.join(parts)


def segment_rows(rule, stamps, positions, velocities=None):
    """Segmenter.update over the rows of a recording, in array code: a Segmentation."""
    stamps = np.asarray(stamps, dtype=float)
    positions = np.asarray(positions, dtype=float)
    n = len(stamps)
    role = np.full(n, IGNORED, dtype=np.int8)
    if not n:
        return Segmentation(role, np.zeros(0, dtype=int), 0, 0)
    # A row is compared with the last row before it whose stamp did not go back: the
    # running maximum of the stamps before it, reached by exactly those rows.
    considered = np.ones(n, dtype=bool)
    considered[1:] = stamps[1:] >= np.maximum.accumulate(stamps)[:-1]
    rows = np.flatnonzero(considered)
    repeated = 0
    if velocities is not None:
        # A stale row repeats the row before it, so comparing neighbours finds each one;
        # dropped, they leave the chain the stream compares along.
        repeats = np.empty(len(rows) - 1, dtype=np.bool_)
        stale_pairs(stamps[rows], positions[rows],
                    np.asarray(velocities, dtype=float)[rows], repeats)
        repeated = int(repeats.sum())
        rows = rows[np.concatenate([[True], ~repeats])]
    kind = np.empty(len(rows) - 1, dtype=np.int8)
    pair_kinds(stamps[rows], positions[rows], rule.speed_limits, rule.wraps, kind)
    role[rows[0]] = START
    role[rows[1:]] = _ROLE[kind]
    segment = np.cumsum(role == START) - 1
    return Segmentation(role, segment, int(np.sum(kind == _JUMP)), int(np.sum(kind == _GAP)),
                        repeated)
