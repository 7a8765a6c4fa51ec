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
"""
import numpy as np

from torque_calib_ros.core.errors import InputError

# Offline (zero-phase) there is no delay to trade: the bandwidth only sets what noise gets
# through, and 20 Hz keeps a 17-bit encoder's steps out (docs/dynamics.md).
DEFAULT_BANDWIDTH = 20.0   # Hz
# Live (causal) each stage delays by 0.32 / bandwidth: 40 Hz (8 ms) keeps a 1 rad/s motion
# within 3x the still error with the driver's velocities.
CAUSAL_BANDWIDTH = 40.0   # Hz
# A gap longer than this is a restart, not a step: the filters start again.
MAX_GAP = 0.5   # s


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

    update() takes each joint state in stamp order; a stamp that does not advance leaves
    the estimate as it was, a gap over MAX_GAP restarts the filters: the velocity from the
    slope of the first two positions, the acceleration from zero.
    """

    def __init__(self, bandwidth=CAUSAL_BANDWIDTH):
        self.bandwidth = check_bandwidth(bandwidth)
        self._velocity = DerivativeFilter(bandwidth, start_on_slope=True)
        self._acceleration = DerivativeFilter(bandwidth)
        self._stamp = None
        self.velocities = self.accelerations = None

    @property
    def delay(self):
        """Delay of the acceleration with measured velocities [s] (twice without)."""
        return derivative_delay(self.bandwidth)

    def update(self, stamp, positions, velocities=None):
        """Return (velocities, accelerations) after the joint state at `stamp` [s]."""
        positions = np.asarray(positions, dtype=float)
        dt = None if self._stamp is None else stamp - self._stamp
        if dt is not None and dt <= 0.0:
            return self.velocities, self.accelerations
        if dt is None or dt > MAX_GAP:
            self._velocity.x1 = self._acceleration.x1 = None
            dt = 0.0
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


def joint_motion(stamps, positions, velocities=None, bandwidth=None, zero_phase=False):
    """
    Return (velocities, accelerations), each (N, n), of a recorded time series.

    Causal: the estimator node's filters, row by row in stamp order, so offline and online
    agree. zero_phase: each forward stage is followed by the same filter's low-pass run
    backward in time, which cancels its delay: a recording can look ahead, a live arm not.
    bandwidth None: DEFAULT_BANDWIDTH zero-phase, CAUSAL_BANDWIDTH causal.
    """
    if bandwidth is None:
        bandwidth = DEFAULT_BANDWIDTH if zero_phase else CAUSAL_BANDWIDTH
    stamps = np.asarray(stamps, dtype=float)
    positions = np.asarray(positions, dtype=float)
    motion = JointMotion(bandwidth)
    v_out = np.empty_like(positions)
    a_out = np.empty_like(positions)
    for k in range(len(stamps)):
        v, a = motion.update(stamps[k], positions[k],
                             None if velocities is None else velocities[k])
        v_out[k], a_out[k] = v, a
    if zero_phase:
        if velocities is None:
            v_out = backward_lowpass(stamps, v_out, bandwidth)
            a_out = backward_lowpass(stamps, a_out, bandwidth)
        a_out = backward_lowpass(stamps, a_out, bandwidth)
    return v_out, a_out


def backward_lowpass(stamps, values, bandwidth):
    """Run the filter's x1 (w^2 / (s + w)^2) from the last row to the first: delay -2 / w."""
    stage = DerivativeFilter(bandwidth)
    out = np.empty_like(values)
    later = None
    for k in range(len(stamps) - 1, -1, -1):
        dt = 0.0 if later is None else later - stamps[k]
        if later is not None and dt <= 0.0:
            out[k] = stage.x1   # a repeated stamp holds, as forward
            continue
        if dt > MAX_GAP:
            stage.x1 = None
        stage.step(values[k], dt)
        out[k] = stage.x1
        later = stamps[k]
    return out
