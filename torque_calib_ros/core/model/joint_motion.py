"""
Joint velocities and accelerations from stamped joint states, causally, for the dynamics.

Each derivative comes from a critically damped second-order state-variable filter

    x1' = x2,    x2' = w^2 (u - x1) - 2 w x2,    w = 2 pi bandwidth,

whose x2 is the derivative of u through w^2 / (s + w)^2: unity gain at low frequency, a
group delay of 2 / w there (about 0.32 / bandwidth s), and noise above the bandwidth rolled
off at 40 dB per decade. It is discretised exactly for each step's own dt with u taken as
linear between samples (first-order hold), so irregular or dropped stamps cost nothing and
the input's steps between samples put no ripple into the derivative.

The velocity stage always runs on the positions, so no filter state is ever older than the
last joint state, whatever the messages carry. Where a joint state has a measured velocity
(JointState.velocity; per joint, NaN where a message has none) it is used as it comes, and
the acceleration is the filter's derivative of the velocities used: one stage of delay. A
joint whose velocity comes and goes (two publishers on /joint_states, a driver that leaves
some out) is bridged: at each change of source the velocity continues from the last one by
the differentiated change, and the offset between the sources decays at the filter's rate,
so neither the velocity nor the acceleration steps at the seam. With positions only, the
velocity stage's output is the velocity and the acceleration stage follows it: twice the
delay. The trade-off is in docs/dynamics.md.

Nothing is differentiated across a split of the stream (core/model/segments.py: a time gap, or a
position jump no joint can make): each segment starts its filters again, and a segment of
one joint state is still (its given velocities, no acceleration). A continuous joint is
differentiated unwrapped (segments.py).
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
    """
    One state-variable filter stage per joint; x2 is the filtered derivative of u.

    The reference the compiled loops are checked against (the zero-phase backward pass is
    its x1 run backward in time: _lowpass_back_rows).
    """

    def __init__(self, bandwidth):
        self.w = 2.0 * np.pi * check_bandwidth(bandwidth)
        self.x1 = self.x2 = self.u = None

    def reset(self, u):
        self.u = np.array(u, dtype=float)
        self.x1 = self.u.copy()
        self.x2 = np.zeros_like(self.x1)

    def step(self, u, dt):
        """Advance by dt [s] with u ramping from the last input; return the derivative."""
        if self.x1 is None:
            self.reset(u)
            return self.x2.copy()
        filter_step(self.x1, self.x2, self.u, np.asarray(u, dtype=float), dt, self.w, True)
        return self.x2.copy()


# The rows of a JointMotion's state (motion_step): the velocity stage on the positions, the
# acceleration stage, the bridge between velocity sources, and what the last step used.
VX1, VX2, VU, AX1, AX2, AU, OFFSET, LAST_U, LAST_VD, WAS_MEASURED = range(10)
# Its flags: each stage has a state; the velocity stage has its slope; the last step's
# differentiated velocity was a real one (primed).
V_HAS, V_PRIMED, A_HAS, VD_VALID = range(4)


@kernel
def motion_step(state, flags, q, measured, dt, w, start, v_out, a_out):
    """
    One joint state's velocities and accelerations into v_out, a_out (see the module).

    state (10, n) and flags (4,): the filters' and the bridge's (rows VX1.., flags V_HAS..),
    in place. q: the positions (unwrapped), measured: the measured velocities, NaN where
    none; dt from the last state kept (0 at a start); start: the first of a segment.
    """
    n = len(q)
    if start:
        flags[V_HAS] = flags[A_HAS] = 0
    if not flags[V_HAS]:
        for j in range(n):
            state[VX1, j], state[VX2, j], state[VU, j] = q[j], 0.0, q[j]
        flags[V_HAS], flags[V_PRIMED] = 1, 0
    else:
        # The second state of a segment starts the stage on its ramp: an arm already
        # moving when the stream starts (or resumes) reads no false acceleration.
        filter_step(state[VX1], state[VX2], state[VU], q, dt, w, flags[V_PRIMED] != 0)
        flags[V_PRIMED] = 1
    unmeasured = False
    for j in range(n):
        unmeasured = unmeasured or not math.isfinite(measured[j])
    if unmeasured and not flags[V_PRIMED]:
        # No slope yet for a joint without a measured velocity: still, and the
        # acceleration stage starts on the first real velocity.
        for j in range(n):
            v_out[j] = measured[j] if math.isfinite(measured[j]) else 0.0
            a_out[j] = 0.0
        flags[A_HAS] = 0
    else:
        decay = math.exp(-w * dt)
        for j in range(n):
            m = math.isfinite(measured[j])
            vd = state[VX2, j]
            source = measured[j] if m else vd
            if start:
                offset = 0.0
            elif m != (state[WAS_MEASURED, j] != 0.0):
                # A change of source: continue from the last velocity by the change the
                # positions show (none when they showed nothing yet).
                offset = (state[LAST_U, j] + (vd - state[LAST_VD, j]) - source
                          if flags[VD_VALID] else 0.0)
            else:
                offset = state[OFFSET, j] * decay
            state[OFFSET, j] = offset
            v_out[j] = source + offset
        if not flags[A_HAS]:
            for j in range(n):
                state[AX1, j], state[AX2, j], state[AU, j] = v_out[j], 0.0, v_out[j]
                a_out[j] = 0.0
            flags[A_HAS] = 1
        else:
            filter_step(state[AX1], state[AX2], state[AU], v_out, dt, w, True)
            for j in range(n):
                a_out[j] = state[AX2, j]
    for j in range(n):
        state[LAST_U, j] = v_out[j]
        state[LAST_VD, j] = state[VX2, j]
        state[WAS_MEASURED, j] = 1.0 if math.isfinite(measured[j]) else 0.0
    flags[VD_VALID] = flags[V_PRIMED]


@kernel
def motion_rows(w, q, measured, dt, restart, v_out, a_out):
    """motion_step down the rows (K, n) of a recording: restart rows start a segment."""
    n = q.shape[1]
    state = np.zeros((10, n))
    flags = np.zeros(4, dtype=np.int8)
    for k in range(len(q)):
        motion_step(state, flags, q[k], measured[k], dt[k], w, restart[k], v_out[k], a_out[k])


class JointMotion:
    """
    Streaming velocities and accelerations of the joints from stamped positions.

    update() takes each joint state in stamp order; one that its segment ignores (a stamp
    that does not advance, a stale read) leaves the estimate as it was; the first of a
    segment (core/model/segments.py: after a gap or a jump) restarts the filters: the velocity from
    the slope of the first two positions, the acceleration from zero. rule: the robot's
    SegmentRule (None: every joint at DEFAULT_SPEED_LIMIT, none continuous).
    """

    def __init__(self, bandwidth=CAUSAL_BANDWIDTH, rule=None):
        self.bandwidth = check_bandwidth(bandwidth)
        self._w = 2.0 * np.pi * self.bandwidth
        self._rule = rule
        self.segments = None if rule is None else Segmenter(rule)
        self._stamp = None
        self._state = self._flags = self._unknown = None
        self.velocities = self.accelerations = None
        self.measured = True    # every joint's velocity was measured in the last state

    @property
    def rule(self):
        """Return the SegmentRule the stream is split by (None: the default one)."""
        return self._rule

    @property
    def delay(self):
        """Delay of the acceleration with measured velocities [s] (twice without)."""
        return derivative_delay(self.bandwidth)

    @property
    def segment(self):
        """Return the current segment's number (-1 before the first joint state)."""
        return -1 if self.segments is None else self.segments.segment

    @property
    def positions(self):
        """Return the last kept state's positions, continuous joints unwrapped (or None)."""
        return None if self.segments is None else self.segments.unwrapped

    def update(self, stamp, positions, velocities=None):
        """
        Return (velocities, accelerations) after the joint state at `stamp` [s].

        velocities: measured, per joint (NaN where this state has none), or None.
        """
        positions = np.asarray(positions, dtype=float)
        if self.segments is None:
            self.segments = Segmenter(self._rule or SegmentRule.default(len(positions)))
        role = self.segments.update(stamp, positions, velocities)
        if role == IGNORED:
            return self.velocities, self.accelerations
        n = len(positions)
        if self._state is None:
            self._state = np.zeros((10, n))
            self._flags = np.zeros(4, dtype=np.int8)
            self._unknown = np.full(n, np.nan)
        dt = 0.0 if role == START else stamp - self._stamp
        self._stamp = stamp
        measured = (self._unknown if velocities is None
                    else np.asarray(velocities, dtype=float))
        self.measured = velocities is not None and bool(np.isfinite(measured).all())
        v, a = np.empty(n), np.empty(n)
        motion_step(self._state, self._flags, self.segments.unwrapped, measured, dt, self._w,
                    role == START, v, a)
        self.velocities, self.accelerations = v, a
        return v, a


def joint_motion(stamps, positions, velocities=None, bandwidth=None, zero_phase=False,
                 rule=None, segmentation=None):
    """
    Return (velocities, accelerations), each (N, n), of a recorded time series.

    Causal: the estimator node's filters (JointMotion) in stamp order, so offline and online
    agree. zero_phase: each forward stage is followed by the same filter's low-pass run
    backward in time, which cancels its delay: a recording can look ahead, a live arm not.
    bandwidth None: DEFAULT_BANDWIDTH zero-phase, CAUSAL_BANDWIDTH causal. The segments
    (core/model/segments.py) restart every filter, backward too; segmentation:
    segment_rows' of these rows when the caller has it (else computed with `rule`).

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
    q = segmentation.unwrapped if segmentation.unwrapped is not None else positions
    measured = (np.full((len(kept), positions.shape[1]), np.nan) if velocities is None
                else np.asarray(velocities, dtype=float)[kept])
    v, a = np.empty(measured.shape), np.empty(measured.shape)
    motion_rows(w, np.ascontiguousarray(q[kept]), np.ascontiguousarray(measured),
                np.ascontiguousarray(dt), np.ascontiguousarray(restart), v, a)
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
    x1 = np.empty(values.shape)
    lowpass_rows(w, np.ascontiguousarray(values[::-1]), back_dt, back_restart, x1)
    return x1[::-1]


@kernel
def lowpass_rows(w, u, dt, restart, x1_out):
    """
    Run DerivativeFilter's x1 down the rows of u (K, n) into x1_out: its low-pass.

    dt (K,) from the previous row; restart rows reset the filter to (u, 0), the others take
    filter_step.
    """
    n = u.shape[1]
    x1, x2, u0 = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(len(u)):
        if restart[k]:
            for j in range(n):
                x1[j], x2[j], u0[j] = u[k, j], 0.0, u[k, j]
        else:
            filter_step(x1, x2, u0, u[k], dt[k], w, True)
        x1_out[k] = x1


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
