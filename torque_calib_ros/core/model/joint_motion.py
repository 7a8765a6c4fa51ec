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
import numpy as np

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
        w = self.w
        u = np.array(u, dtype=float)
        # A ramp u0 + r t is followed at x1 = u - 2 r / w, x2 = r; the rest decays by
        # e^{A dt} of the critically damped pair, written out. Exact for inputs linear over
        # the step, so no staircase ripple reaches the derivative.
        r = (u - self.u) / dt
        if not self.primed:
            # The second sample starts the filter on its ramp: an arm already moving when
            # the stream starts (or resumes) reads no false acceleration. Only for clean
            # inputs (positions): a two-sample slope of a noisy one is mostly noise.
            self.x1, self.x2, self.u, self.primed = u - 2.0 * r / w, r, u, True
            return self.x2.copy()
        h1 = self.x1 - (self.u - 2.0 * r / w)
        h2 = self.x2 - r
        e = np.exp(-w * dt)
        self.x1 = u - 2.0 * r / w + e * ((1.0 + w * dt) * h1 + dt * h2)
        self.x2 = r + e * (-w * w * dt * h1 + (1.0 - w * dt) * h2)
        self.u = u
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

    Array code (_stage): the same per-dt recurrences as JointMotion, solved a block of rows
    at a time; they agree with it to rounding (test/test_dynamics.py).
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
    it on the slope from the previous row. Every other row is the exact step, an affine map
    s_k = A_k s_k-1 + b_k of the state whose A_k (2 x 2) depends on dt only; the recurrence
    is run for blocks of rows side by side, then the blocks chained by their products of A.
    """
    k, n = u.shape
    reset = restart | prime
    safe = np.where(reset & ~prime, 1.0, dt)
    u_prev = np.vstack([u[:1], u[:-1]])
    r = (u - u_prev) / safe[:, None]
    e = np.exp(-w * safe)
    wdt = w * safe
    a11, a12 = e * (1.0 + wdt), e * safe
    a21, a22 = -e * w * wdt, e * (1.0 - wdt)
    ramp = u - 2.0 * r / w
    c1 = u_prev - 2.0 * r / w   # the state a ramp from u_prev is followed at
    b1 = ramp - (a11[:, None] * c1 + a12[:, None] * r)
    b2 = r - (a21[:, None] * c1 + a22[:, None] * r)
    b1 = np.where(restart[:, None], u, np.where(prime[:, None], ramp, b1))
    b2 = np.where(restart[:, None], 0.0, np.where(prime[:, None], r, b2))
    for a in (a11, a12, a21, a22):
        a[reset] = 0.0
    size = max(16, int(np.ceil(np.sqrt(k))))
    blocks = -(-k // size)
    pad = blocks * size - k

    def shaped(x, fill):
        x = np.concatenate([x, np.full((pad,) + x.shape[1:], fill)])
        return x.reshape((blocks, size) + x.shape[1:])

    fills = ((a11, 1.0), (a12, 0.0), (a21, 0.0), (a22, 1.0))
    a11, a12, a21, a22 = (shaped(a, f) for a, f in fills)
    b1, b2 = shaped(b1, 0.0), shaped(b2, 0.0)
    # Within each block from a zero state (s) and the product of its A so far (p).
    s1, s2 = np.empty_like(b1), np.empty_like(b2)
    p11, p12, p21, p22 = (np.empty_like(a11) for _ in range(4))
    s1[:, 0], s2[:, 0] = b1[:, 0], b2[:, 0]
    p11[:, 0], p12[:, 0], p21[:, 0], p22[:, 0] = a11[:, 0], a12[:, 0], a21[:, 0], a22[:, 0]
    for t in range(1, size):
        q11, q12, q21, q22 = (x[:, t, None] for x in (a11, a12, a21, a22))
        s1[:, t] = q11 * s1[:, t - 1] + q12 * s2[:, t - 1] + b1[:, t]
        s2[:, t] = q21 * s1[:, t - 1] + q22 * s2[:, t - 1] + b2[:, t]
        q11, q12, q21, q22 = q11[:, 0], q12[:, 0], q21[:, 0], q22[:, 0]
        p11[:, t], p12[:, t] = (q11 * p11[:, t - 1] + q12 * p21[:, t - 1],
                                q11 * p12[:, t - 1] + q12 * p22[:, t - 1])
        p21[:, t], p22[:, t] = (q21 * p11[:, t - 1] + q22 * p21[:, t - 1],
                                q21 * p12[:, t - 1] + q22 * p22[:, t - 1])
    # The state entering each block, block by block.
    in1, in2 = np.zeros((blocks, n)), np.zeros((blocks, n))
    for c in range(1, blocks):
        last1, last2 = in1[c - 1], in2[c - 1]
        in1[c] = s1[c - 1, -1] + p11[c - 1, -1] * last1 + p12[c - 1, -1] * last2
        in2[c] = s2[c - 1, -1] + p21[c - 1, -1] * last1 + p22[c - 1, -1] * last2
    x1 = s1 + p11[..., None] * in1[:, None] + p12[..., None] * in2[:, None]
    x2 = s2 + p21[..., None] * in1[:, None] + p22[..., None] * in2[:, None]
    return x1.reshape(-1, n)[:k], x2.reshape(-1, n)[:k]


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
