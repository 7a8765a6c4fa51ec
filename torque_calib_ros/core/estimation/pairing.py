"""Pairing each gauge sample with the joint state of its instant (calibrate, estimator, bags)."""
from dataclasses import dataclass
import math

from torque_calib_ros.core.errors import MessageError

# The nodes' default max_sync_error: a gauge sample further than this from the nearest
# joint state is not used [s].
MAX_SYNC_ERROR = 0.01
# Joint states kept for pairing, at first; the ring grows (see PairingBuffer.add) until it
# spans max_sync_error plus STALL_SPAN at the rate in use, up to MAX_PAIRING_CAPACITY.
PAIRING_CAPACITY = 64
MAX_PAIRING_CAPACITY = 8192
# After a stall of the node the joint states queued meanwhile may be taken before the
# gauges of the same instants: their joint states must still be here then.
STALL_SPAN = 0.05   # s
# Interpolating between two joint states further apart than this in any joint would cut a
# corner (or wrap a continuous joint the long way round): the nearest one is used instead.
MAX_INTERPOLATION_STEP = 0.5   # rad or m


@dataclass
class JointSample:
    stamp: float          # header stamp, or arrival time when the message had none
    arrival: float        # node clock when it arrived
    positions: list
    velocities: object = None      # at the same stamp, when the node tracks them
    accelerations: object = None
    segment: int = 0               # its segment of the joint stream (core/model/segments.py)


class PairingBuffer:
    """
    The last joint states, to pair each gauge sample with the one nearest in time.

    Gauge samples with a stamp are compared with joint-state stamps; without one, arrival
    times are compared, so the two clocks are never mixed.
    """

    def __init__(self, max_sync_error, stale_timeout=None, capacity=PAIRING_CAPACITY):
        self.max_sync_error = max_sync_error
        self.stale_timeout = stale_timeout
        self._ring = [None] * capacity
        self._next = 0
        self.latest = None
        self._held = None

    def add(self, sample):
        """Store a joint state; returns the gauge item held for it, if any (see hold)."""
        oldest = self._ring[self._next]
        if (oldest is not None and len(self._ring) < MAX_PAIRING_CAPACITY
                and sample.stamp - oldest.stamp < self.max_sync_error + STALL_SPAN):
            # Too short for this rate: twice as long, oldest first, new slots at the end.
            self._ring = (self._ring[self._next:] + self._ring[:self._next]
                          + [None] * len(self._ring))
            self._next = len(self._ring) // 2
        self._ring[self._next] = sample
        self._next = (self._next + 1) % len(self._ring)
        self.latest = sample
        held, self._held = self._held, None
        return held

    def hold(self, item, gauge_stamp, error):
        """
        Keep one stamped gauge item, newer than every joint state here, for the next one.

        The topics are delivered independently, so the joint state of the same instant may
        still be on its way. True when held (the caller retries it when add() hands it
        back); False when the pairing error stands.
        """
        if (error.kind != 'out of sync' or gauge_stamp is None or self._held is not None
                or gauge_stamp <= self.latest.stamp):
            return False
        self._held = item
        return True

    def hold_for_own(self, item, gauge_stamp, joint):
        """
        Keep one stamped gauge item whose nearest joint state is of another instant.

        When the gauge is newer than every joint state here, the joint state of its own
        instant may still be on its way; pairing it with an older pose would put the arm's
        motion into the estimate (and the fault monitor's residual). True when held.
        """
        if (gauge_stamp is None or self._held is not None or joint.stamp == gauge_stamp
                or gauge_stamp <= self.latest.stamp):
            return False
        self._held = item
        return True

    def joint_at(self, gauge_stamp, joint):
        """
        Give the joint state at a stamped gauge sample's instant: (JointSample, interpolated).

        Between the two joint states around it (at most max_sync_error apart), linearly
        interpolated (velocities and accelerations too), so the arm's motion between
        samples is not an error; otherwise the nearest one, `joint`, with interpolated
        False (unless it is of the same instant).
        """
        if gauge_stamp is None or joint.stamp == gauge_stamp:
            return joint, gauge_stamp is not None
        before = after = None
        # Newest first, as in pair(): once older than max_sync_error before the gauge, no
        # joint state further back can bracket it.
        oldest = gauge_stamp - self.max_sync_error
        ring, n = self._ring, len(self._ring)
        for k in range(1, n + 1):
            s = ring[(self._next - k) % n]
            if s is None or s.stamp < oldest:
                break
            if s.stamp <= gauge_stamp and (before is None or s.stamp > before.stamp):
                before = s
            if s.stamp >= gauge_stamp and (after is None or s.stamp < after.stamp):
                after = s
        if before is None or after is None or after.stamp - before.stamp > self.max_sync_error:
            return joint, False
        q0, q1 = before.positions, after.positions
        if (before.segment != after.segment
                or max(abs(b - a) for a, b in zip(q0, q1)) > MAX_INTERPOLATION_STEP):
            # Across a jump there is no motion to interpolate: the nearest pose it is.
            return joint, False
        w = (gauge_stamp - before.stamp) / (after.stamp - before.stamp)

        def between(x0, x1):
            return None if x0 is None or x1 is None else [a + w * (b - a)
                                                          for a, b in zip(x0, x1)]
        return JointSample(gauge_stamp, joint.arrival, between(q0, q1),
                           between(before.velocities, after.velocities),
                           between(before.accelerations, after.accelerations),
                           before.segment), True

    def pair(self, gauge_stamp, arrival):
        """-> the nearest JointSample; MessageError when there is none close enough."""
        if self.latest is None:
            raise MessageError('no joint state', 'no joint state received yet')
        age = arrival - self.latest.arrival
        if self.stale_timeout is not None and age > self.stale_timeout:
            raise MessageError('stale joint states', f'joint states are stale (last one '
                               f'{age:.3f} s ago, stale_timeout {self.stale_timeout:g} s)')
        use_stamp = gauge_stamp is not None
        t = gauge_stamp if use_stamp else arrival
        best, best_gap = None, math.inf
        # Newest first; joint states come in time order, so once they are older than the
        # best gap allows, none further back can be nearer.
        ring, n = self._ring, len(self._ring)
        for k in range(1, n + 1):
            s = ring[(self._next - k) % n]
            if s is None:
                break
            st = s.stamp if use_stamp else s.arrival
            gap = abs(st - t)
            if gap < best_gap:
                best, best_gap = s, gap
            elif st < t - best_gap:
                break
        if best_gap > self.max_sync_error:
            raise MessageError('out of sync', f'no joint state within max_sync_error '
                               f'{self.max_sync_error:g} s of the gauge sample '
                               f'(nearest {best_gap:.3f} s away)')
        return best


def pair_gauge(pairing, order, item, stamp, arrival, may_hold=True, arrival_tolerance=None):
    """
    Pair one gauge sample with the joint state of its instant: every stream's one way.

    pairing: the PairingBuffer of the joint states; order: a StampOrder
    (core/estimation/stamp_order.py) that checks the gauge's stamp first (the caller calls
    its used() once the sample is taken). A gauge newer than every joint state here waits
    for the next one (hold, then hold_for_own): `item` is what pairing.add() hands back
    then, to be passed in again with may_hold False.
    -> (state, synchronous) of joint_at (the joint state at the gauge's stamp,
    interpolated), or None when held; MessageError when it cannot be paired. Without a
    stamp, synchronous says its arrival is within arrival_tolerance of its joint state's
    (never when arrival_tolerance is None).
    """
    try:
        order.check(stamp, arrival)
        joint = pairing.pair(stamp, arrival)
    except MessageError as e:
        if may_hold and pairing.hold(item, stamp, e):
            return None
        raise
    if may_hold and pairing.hold_for_own(item, stamp, joint):
        return None
    state, synchronous = pairing.joint_at(stamp, joint)
    if stamp is None and arrival_tolerance is not None:
        synchronous = abs(arrival - joint.arrival) <= arrival_tolerance
    return state, synchronous
