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

Between consecutive joint states (the previous one: the last that was not ignored):
- the stamp repeats the last or goes back by up to RESET_JUMP: ignored and counted,
  whatever the positions. Drivers repeat a stamp when a read missed the new cycle, and
  messages come reordered; taken as motion, a step in no time would be an infinitely fast
  move (or a false jump), and only stamps measure time (DDS delivers in bursts);
- the stamps are more than MAX_GAP apart, or go back by more than RESET_JUMP (a new time
  base: a restarted simulation, a bag played again): a gap, a new segment;
- some joint moved more than SPEED_MARGIN x its speed limit x dt + STEP_TOLERANCE: a jump,
  a new segment;
- the same positions and the same non-zero velocities at a later stamp: a driver's stale
  read (a real Panda log at 1 kHz has about 6 % of them), ignored and counted; the state it
  repeats stays the one the next is compared with;
- otherwise the same segment.

A continuous joint reports its position wrapped to (-pi, pi]: its step is the short way
round, and every state that is not ignored also gets its positions unwrapped (each step
the shortest one from the last), which is what the filters differentiate, the pairing
interpolates and a still period averages.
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
# Stamps going back by more than this are a new time base (a restarted simulation, a bag
# played again), taken as it comes rather than refused until it catches up: the joint
# states' and the gauges' (core/estimation/stamp_order.py) alike.
RESET_JUMP = 1.0   # s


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
_NEXT, _GAP, _JUMP, _DUPLICATE, _STALE = 0, 1, 2, 3, 4
_ROLE = np.array([SAME, START, START, IGNORED, IGNORED], dtype=np.int8)
_TURN = 2.0 * math.pi


@kernel
def pair_kind(dt, positions, previous, speed_limits, wraps):
    """
    Judge one consecutive pair of joint states: _NEXT, _GAP, _JUMP or _DUPLICATE.

    A stamp that does not advance (back by up to RESET_JUMP): a duplicate, whatever the
    positions. A jump: some joint moved more than SPEED_MARGIN x its limit x dt +
    STEP_TOLERANCE; a continuous joint's reading wraps at +-pi, so its step is the short way
    round.
    """
    if -RESET_JUMP <= dt <= 0.0:
        return _DUPLICATE
    if dt > MAX_GAP or dt < -RESET_JUMP:
        return _GAP
    for j in range(len(positions)):
        step = abs(positions[j] - previous[j])
        if wraps[j]:
            wrapped = step % _TURN
            step = wrapped if wrapped < _TURN - wrapped else _TURN - wrapped
        if step > SPEED_MARGIN * (dt * speed_limits[j]) + STEP_TOLERANCE:
            return _JUMP
    return _NEXT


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
def state_kind(dt, positions, previous, velocities, previous_velocities, speed_limits,
               wraps):
    """
    Judge a joint state against the last one kept: _NEXT, _GAP, _JUMP, _DUPLICATE, _STALE.

    The one decision of the stream (Segmenter) and the recordings (segment_kinds) alike;
    velocities of no length: the states carry none (no stale read can be told).
    """
    if (len(velocities) and len(previous_velocities)
            and stale(dt, positions, previous, velocities, previous_velocities)):
        return _STALE
    return pair_kind(dt, positions, previous, speed_limits, wraps)


@kernel
def segment_kinds(stamps, positions, velocities, speed_limits, wraps, kinds):
    """
    state_kind of every row after the first into kinds (K,), as the stream takes them.

    Each row against the last row kept before it (not a duplicate, not stale).
    velocities: (K, n), or (K, 0) when the rows carry none.
    """
    last = 0
    kinds[0] = _NEXT
    for k in range(1, len(stamps)):
        kinds[k] = state_kind(stamps[k] - stamps[last], positions[k], positions[last],
                              velocities[k], velocities[last], speed_limits, wraps)
        if kinds[k] != _DUPLICATE and kinds[k] != _STALE:
            last = k


@kernel
def unwrap_step(positions, previous, previous_unwrapped, wraps, out):
    """
    Unwrapped positions into out: each continuous joint's shortest step from `previous`.

    previous: the raw positions of the last state kept, previous_unwrapped its unwrapped
    ones. The others are copied: only a continuous joint's reading is taken modulo 2 pi.
    """
    for j in range(len(positions)):
        if wraps[j]:
            step = positions[j] - previous[j]
            out[j] = previous_unwrapped[j] + (step - _TURN * math.floor(step / _TURN + 0.5))
        else:
            out[j] = positions[j]


@kernel
def unwrap_rows(positions, kept, wraps, out):
    """
    unwrap_step down the rows (K, n) into out: each from the last kept row before it.

    The rows that are not kept (ignored by their segment) are unwrapped too, from the last
    kept one, but are not stepped from.
    """
    raw = positions[0].copy()
    out[0] = positions[0]
    last = out[0].copy()
    for k in range(1, len(positions)):
        unwrap_step(positions[k], raw, last, wraps, out[k])
        if kept[k]:
            raw[:] = positions[k]
            last[:] = out[k]


class Segmenter:
    """The segment of each joint state of a stream, as it comes (see the module)."""

    def __init__(self, rule):
        self.rule = rule
        self._wraps = bool(np.any(rule.wraps))
        self._stamp = None
        self._positions = None
        self._velocities = None
        self.unwrapped = None      # the unwrapped positions of the last state kept
        self.segment = -1          # the current segment's number, from 0
        self.jumps = self.gaps = self.stale = 0
        self.repeated = 0          # states whose stamp did not advance (same or back)
        self.last_role = None      # what the last joint state was to its segment

    def update(self, stamp, positions, velocities=None):
        """
        -> START (a new segment begins here), SAME, or IGNORED (back, repeated, stale).

        After a state that is not ignored, `unwrapped` holds its positions unwrapped.
        """
        self.last_role = role = self._role(stamp, np.asarray(positions, dtype=float),
                                           None if velocities is None
                                           else np.asarray(velocities, dtype=float))
        if role == START:
            self.segment += 1
        return role

    def unwrap(self, positions):
        """Positions unwrapped from the last state kept (the same ones without a wrap)."""
        positions = np.asarray(positions, dtype=float)
        if not self._wraps or self._positions is None:
            return positions
        unwrapped = np.empty_like(positions)
        unwrap_step(positions, self._positions, self.unwrapped, self.rule.wraps, unwrapped)
        return unwrapped

    def _keep(self, stamp, positions, velocities):
        self.unwrapped = self.unwrap(positions)
        self._stamp, self._positions, self._velocities = stamp, positions, velocities

    def _role(self, stamp, positions, velocities):
        if self._stamp is None:
            self._keep(stamp, positions, velocities)
            return START
        kind = state_kind(stamp - self._stamp, positions, self._positions,
                          _NONE if velocities is None else velocities,
                          _NONE if self._velocities is None else self._velocities,
                          self.rule.speed_limits, self.rule.wraps)
        self.repeated += kind == _DUPLICATE
        self.stale += kind == _STALE
        self.gaps += kind == _GAP
        self.jumps += kind == _JUMP
        if kind != _DUPLICATE and kind != _STALE:
            self._keep(stamp, positions, velocities)
        return int(_ROLE[kind])


# The velocities of a state that carries none.
_NONE = np.zeros(0)


@dataclass
class Segmentation:
    """The segments of a recording, row by row."""

    role: np.ndarray      # (N,) SAME, START or IGNORED, as Segmenter.update gives them
    segment: np.ndarray   # (N,) the segment of each row (an ignored row: the current one)
    jumps: int
    gaps: int
    stale: int = 0        # ignored rows that repeat the driver's last state (of `ignored`)
    unwrapped: np.ndarray = None   # (N, n) the positions, continuous joints unwrapped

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
            parts.append(f'{ignored} row{"s" if ignored != 1 else ""} whose stamp repeats or '
                         'goes back dropped')
        return ', '.join(parts)


def segment_rows(rule, stamps, positions, velocities=None):
    """Segmenter.update over the rows of a recording, compiled: a Segmentation."""
    stamps = np.asarray(stamps, dtype=float)
    positions = np.ascontiguousarray(positions, dtype=float)
    n = len(stamps)
    if not n:
        return Segmentation(np.full(0, IGNORED, dtype=np.int8), np.zeros(0, dtype=int), 0, 0,
                            unwrapped=positions)
    v = (np.zeros((n, 0)) if velocities is None
         else np.ascontiguousarray(velocities, dtype=float))
    kind = np.empty(n, dtype=np.int8)
    segment_kinds(stamps, positions, v, rule.speed_limits, rule.wraps, kind)
    role = _ROLE[kind]
    role[0] = START
    segment = np.cumsum(role == START) - 1
    unwrapped = positions
    if np.any(rule.wraps):
        unwrapped = np.empty_like(positions)
        unwrap_rows(positions, role != IGNORED, rule.wraps, unwrapped)
    counts = np.bincount(kind[1:], minlength=5)
    return Segmentation(role, segment, int(counts[_JUMP]), int(counts[_GAP]),
                        int(counts[_STALE]), unwrapped)
