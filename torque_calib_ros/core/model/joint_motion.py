"""
Joint velocities and accelerations from stamped joint states, causally, for the dynamics.

Each derivative comes from a critically damped second-order state-variable filter

    x1' = x2,    x2' = w^2 (u - x1) - 2 w x2,    w = 2 pi bandwidth,

whose x2 is the derivative of u through w^2 / (s + w)^2: unity gain at low frequency, a
group delay of 2 / w there (about 0.32 / bandwidth s), and noise above the bandwidth rolled
off at 40 dB per decade. It is discretised exactly for each step's own dt with u taken as
linear between samples (first-order hold), so irregular or dropped stamps cost nothing and
the input's steps between samples put no ripple into the derivative.

With measured velocities (JointState.velocity) they are used as they come and the
acceleration is the filter's derivative of them. With positions only, a first filter gives
the velocity and a second one, on that velocity, the acceleration: twice the delay. The
trade-off is in docs/dynamics.md.

Nothing is differentiated across a split of the stream (core/model/segments.py: a time gap, or a
position jump no joint can make): each segment starts its filters again, and a segment of
one joint state is still (its given velocities, no acceleration).
"""
import math

import numpy as np

from torque_calib_ros.core.compiled import kernel
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.segments import (IGNORED, segment_rows, Segmenter, SegmentRule,
                                                  START)

# Offline (zero-phase) there is no delay to trade: the bandwidth only sets what noise gets
# through, and 20 Hz keeps a 17-bit encoder's steps out (docs/dynamics.md).
DEFAULT_BANDWIDTH = 20.0   # Hz
# Live (causal) each stage delays by 0.32 / bandwidth: 40 Hz (8 ms) keeps a 1 rad/s motion
# within 3x the still error with the driver's velocities.
CAUSAL_BANDWIDTH = 40.0   # Hz


def check_bandwidth(bandwidth):
    if not (np.isfinite(bandwidth) and bandwidth > 0):
        raise InputError(f'differentiation bandwidth must be a positive number of Hz, '
                         f'got {bandwidth}')
    return float(bandwidth)


def derivative_delay(bandwidth):
    """Low-frequency delay [s] of one filter stage: what it costs in phase."""
    return 2.0 / (2.0 * np.pi * bandwidth)


@kernel
def filter_step(x1, x2, u0, u, dt, w, primed):
    """
    Advance one filter stage (x1, x2 per joint, in place) by dt from input u0 to u.

    A ramp u0 + r t is followed at x1 = u - 2 r / w, x2 = r; the rest decays by e^{A dt} of
    the critically damped pair, written out. Exact for inputs linear over the step, so no
    staircase ripple reaches the derivative. Not primed: the stage starts on the ramp.
    u0 becomes u.
    """
    e = math.exp(-w * dt)
    for j in range(len(u)):
        r = (u[j] - u0[j]) / dt
        if primed:
            h1 = x1[j] - (u0[j] - 2.0 * r / w)
            h2 = x2[j] - r
            x1[j] = u[j] - 2.0 * r / w + e * ((1.0 + w * dt) * h1 + dt * h2)
            x2[j] = r + e * (-w * w * dt * h1 + (1.0 - w * dt) * h2)
        else:
            x1[j] = u[j] - 2.0 * r / w
            x2[j] = r
        u0[j] = u[j]


class DerivativeFilter:
    """One state-variable filter stage per joint; x2 is the filtered derivative of u."""

    def __init__(self, bandwidth, start_on_slope=False):
        self.w = 2.0 * np.pi * check_bandwidth(bandwidth)
        self.x1 = self.x2 = self.u = None
        self.start_on_slope = start_on_slope
        self.primed = False

    def reset(self, u):
        self.u = np.array(u, dtype=float)
        self.x1 = self.u.copy()
        self.x2 = np.zeros_like(self.x1)
        self.primed = not self.start_on_slope

    def step(self, u, dt):
        """Advance by dt [s] with u ramping from the last input; return the derivative."""
        if self.x1 is None:
            self.reset(u)
            return self.x2.copy()
        # The second sample of a stage that starts on its slope starts it on its ramp: an
        # arm already moving when the stream starts (or resumes) reads no false
        # acceleration. Only for clean inputs (positions): a two-sample slope of a noisy one
        # is mostly noise.
        filter_step(self.x1, self.x2, self.u, np.asarray(u, dtype=float), dt, self.w,
                    self.primed)
        self.primed = True
        return self.x2.copy()


class JointMotion:
    """
    Streaming velocities and accelerations of the joints from stamped positions.

    update() takes each joint state in stamp order; one that its segment ignores (a stamp
    back, a duplicate) leaves the estimate as it was; the first of a segment (core/segments:
    after a gap or a jump) restarts the filters: the velocity from the slope of the first
    two positions, the acceleration from zero. rule: the robot's SegmentRule (None: every
    joint at DEFAULT_SPEED_LIMIT).
    """

    def __init__(self, bandwidth=CAUSAL_BANDWIDTH, rule=None):
        self.bandwidth = check_bandwidth(bandwidth)
        self._velocity = DerivativeFilter(bandwidth, start_on_slope=True)
        self._acceleration = DerivativeFilter(bandwidth)
        self._rule = rule
        self.segments = None if rule is None else Segmenter(rule)
        self._stamp = None
        self.velocities = self.accelerations = None

    @property
    def delay(self):
        """Delay of the acceleration with measured velocities [s] (twice without)."""
        return derivative_delay(self.bandwidth)

    @property
    def segment(self):
        """Return the current segment's number (-1 before the first joint state)."""
        return -1 if self.segments is None else self.segments.segment

    def update(self, stamp, positions, velocities=None):
        """Return (velocities, accelerations) after the joint state at `stamp` [s]."""
        positions = np.asarray(positions, dtype=float)
        if self.segments is None:
            self.segments = Segmenter(self._rule or SegmentRule.default(len(positions)))
        role = self.segments.update(stamp, positions, velocities)
        if role == IGNORED:
            return self.velocities, self.accelerations
        if role == START:
            self._velocity.x1 = self._acceleration.x1 = None
            dt = 0.0
        else:
            dt = stamp - self._stamp
        self._stamp = stamp
        if velocities is None:
            velocities = self._velocity.step(positions, dt)
            if not self._velocity.primed:
                # No slope yet: the acceleration stage starts on the first real velocity.
                self._acceleration.x1 = None
                self.velocities = velocities
                self.accelerations = np.zeros_like(velocities)
                return self.velocities, self.accelerations
        else:
            velocities = np.array(velocities, dtype=float)
        self.velocities = velocities
        self.accelerations = self._acceleration.step(velocities, dt)
        return self.velocities, self.accelerations


def joint_motion(stamps, positions, velocities=None, bandwidth=None, zero_phase=False,
                 rule=None, segmentation=None):
    """
    Return (velocities, accelerations), each (N, n), of a recorded time series.

    Causal: the estimator node's filters (JointMotion) in stamp order, so offline and online
    agree. zero_phase: each forward stage is followed by the same filter's low-pass run
    backward in time, which cancels its delay: a recording can look ahead, a live arm not.
    bandwidth None: DEFAULT_BANDWIDTH zero-phase, CAUSAL_BANDWIDTH causal. The segments
    (core/segments) restart every filter, backward too; segmentation: segment_rows' of these
    rows when the caller has it (else computed with `rule`).

    The same filter step as JointMotion (filter_step), compiled in a loop over the rows: the
    same numbers (test/test_dynamics.py).
    """
    if bandwidth is None:
        bandwidth = DEFAULT_BANDWIDTH if zero_phase else CAUSAL_BANDWIDTH
    w = 2.0 * np.pi * check_bandwidth(bandwidth)
    stamps = np.asarray(stamps, dtype=float)
    positions = np.asarray(positions, dtype=float)
    if not len(stamps) or positions.ndim != 2 or not np.isfinite(stamps).all():
        return joint_motion_rows(stamps, positions, velocities, bandwidth, zero_phase, rule)
    if segmentation is None:
        segmentation = segment_rows(rule or SegmentRule.default(positions.shape[1]), stamps,
                                    positions, velocities)
    kept, row, dt, restart = _advancing(stamps, segmentation)
    if velocities is None:
        # The velocity stage starts on the slope of the first two positions after each
        # restart; the acceleration stage starts on that first real velocity (0 before).
        prime = np.zeros_like(restart)
        prime[1:] = restart[:-1] & ~restart[1:]
        v = _stage(w, positions[kept], dt, restart, prime)[1]
        a = _stage(w, v, dt, restart | prime, np.zeros_like(restart))[1]
    else:
        v = np.asarray(velocities, dtype=float)[kept]
        a = _stage(w, v, dt, restart, np.zeros_like(restart))[1]
    if zero_phase:
        v, a = _backward(lambda x: _lowpass_back(w, x, dt, restart), v, a, velocities is None)
    return v[row], a[row]


def _advancing(stamps, segmentation):
    """
    Rows that advance the filters, as JointMotion.update takes them (stamps finite, N > 0).

    Returns (kept: their indices, row: for every row the kept row whose output it repeats,
    dt: from the previous kept row, restart: the first of a segment). A row its segment
    ignores (stamp back, duplicate) repeats its output.
    """
    accepted = segmentation.role != IGNORED
    kept = np.flatnonzero(accepted)
    hold = np.maximum.accumulate(np.where(accepted, np.arange(len(stamps)), 0))
    dt = np.diff(stamps[kept], prepend=stamps[kept[0]])
    restart = segmentation.role[kept] == START
    dt[restart] = 0.0
    return kept, np.searchsorted(kept, hold), dt, restart


def _lowpass_back(w, values, dt, restart):
    """Run the filter's x1 from the last kept row to the first, restarting at segment ends."""
    back_dt = np.zeros_like(dt)
    back_dt[1:] = dt[::-1][:-1]
    back_restart = np.ones_like(restart)
    back_restart[1:] = restart[::-1][:-1]
    return _stage(w, values[::-1], back_dt, back_restart, np.zeros_like(restart))[0][::-1]


def _stage(w, u, dt, restart, prime):
    """
    Run DerivativeFilter.step over the rows of u (K, n): its states (x1, x2), each (K, n).

    dt (K,) from the previous row; restart rows reset the filter to (u, 0), prime rows start
    it on the slope from the previous row. The stream's own step (filter_step) in a loop.
    """
    x1, x2 = np.empty(u.shape), np.empty(u.shape)
    stage_rows(w, np.ascontiguousarray(u, dtype=float), np.ascontiguousarray(dt),
               np.ascontiguousarray(restart), np.ascontiguousarray(prime), x1, x2)
    return x1, x2


@kernel
def stage_rows(w, u, dt, restart, prime, x1_out, x2_out):
    """_stage's loop: DerivativeFilter.reset at restart rows, filter_step at the others."""
    n = u.shape[1]
    x1, x2, u0 = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(len(u)):
        if restart[k]:
            for j in range(n):
                x1[j], x2[j], u0[j] = u[k, j], 0.0, u[k, j]
        else:
            filter_step(x1, x2, u0, u[k], dt[k], w, not prime[k])
        x1_out[k] = x1
        x2_out[k] = x2


def joint_motion_rows(stamps, positions, velocities=None, bandwidth=None, zero_phase=False,
                      rule=None):
    """joint_motion by the node's own JointMotion, row by row: the reference it matches."""
    if bandwidth is None:
        bandwidth = DEFAULT_BANDWIDTH if zero_phase else CAUSAL_BANDWIDTH
    stamps = np.asarray(stamps, dtype=float)
    positions = np.asarray(positions, dtype=float)
    motion = JointMotion(bandwidth, rule)
    v_out = np.empty_like(positions)
    a_out = np.empty_like(positions)
    roles = []
    for k in range(len(stamps)):
        v, a = motion.update(stamps[k], positions[k],
                             None if velocities is None else velocities[k])
        v_out[k], a_out[k] = v, a
        roles.append(motion.segments.last_role)
    if not zero_phase:
        return v_out, a_out

    def lowpass(values):
        return _lowpass_back_rows(stamps, values, bandwidth, roles)
    return _backward(lowpass, v_out, a_out, velocities is None)


def _backward(lowpass, v, a, from_positions):
    """Cancel the forward stages' delay: each stage's low-pass run backward (zero phase)."""
    if from_positions:
        v = lowpass(v)
        a = lowpass(a)
    return v, lowpass(a)


def _lowpass_back_rows(stamps, values, bandwidth, roles):
    """_lowpass_back by DerivativeFilter, row by row: the reference it matches."""
    stage = DerivativeFilter(bandwidth)
    out = np.empty_like(values)
    later = None   # the stamp of the next kept row, None at a segment's end
    for k in range(len(stamps) - 1, -1, -1):
        if roles[k] == IGNORED:
            continue
        if later is None:
            stage.reset(values[k])
        else:
            stage.step(values[k], later - stamps[k])
        out[k] = stage.x1
        later = None if roles[k] == START else stamps[k]
    # An ignored row repeats the kept row before it, as forward.
    for k in range(len(stamps)):
        if roles[k] == IGNORED:
            out[k] = out[k - 1]
    return out
