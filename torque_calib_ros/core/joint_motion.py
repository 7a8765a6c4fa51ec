"""
Joint velocities and accelerations from stamped joint states, causally, for the dynamics.

Each derivative comes from a critically damped second-order state-variable filter

    x1' = x2,    x2' = w^2 (u - x1) - 2 w x2,    w = 2 pi bandwidth,

whose x2 is the derivative of u through w^2 / (s + w)^2: unity gain at low frequency, a
group delay of 2 / w there (about 0.32 / bandwidth s), and noise above the bandwidth rolled
off at 40 dB per decade. It is discretised exactly for each step's own dt with u moving
linearly from one sample to the next (first-order hold), so irregular or dropped stamps
cost nothing: a ramp comes out as its exact slope whatever the steps. (A zero-order hold
would see each sample as a step whose timing varies with the stamps' jitter: a 2.5 ms late
sample of a joint at 1 rad/s then reads as a 0.3 rad/s velocity blip at 20 Hz.)

With measured velocities (JointState.velocity) they are used as they come and the
acceleration is the filter's derivative of them. With positions only, a first filter gives
the velocity and a second one, on that velocity, the acceleration: twice the delay. The
trade-off is in docs/dynamics.md.
"""
import numpy as np

from torque_calib_ros.core.errors import InputError

DEFAULT_BANDWIDTH = 20.0   # Hz
# A gap longer than this is a restart, not a step: the filters start again at rest.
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

    def __init__(self, bandwidth):
        self.w = 2.0 * np.pi * check_bandwidth(bandwidth)
        self.x1 = self.x2 = None

    def reset(self, u):
        self.x1 = np.array(u, dtype=float)
        self.x2 = np.zeros_like(self.x1)
        self.u = self.x1.copy()

    def step(self, u, dt):
        """Advance by dt > 0 [s], the input moving linearly to u; return the derivative."""
        if self.x1 is None:
            self.reset(u)
            return self.x2.copy()
        u = np.asarray(u, dtype=float)
        w = self.w
        e = np.exp(-w * dt)
        slope = (u - self.u) / dt
        # Along a ramp the filter settles to x1 = u - 2 slope / w, x2 = slope; the deviation
        # from that decays by e^{A dt} of the critically damped pair, written out.
        lag = 2.0 * slope / w
        d1, d2 = self.x1 - (self.u - lag), self.x2 - slope
        self.x1 = u - lag + e * ((1.0 + w * dt) * d1 + dt * d2)
        self.x2 = slope + e * (-w * w * dt * d1 + (1.0 - w * dt) * d2)
        self.u = u
        return self.x2.copy()


class JointMotion:
    """
    Streaming velocities and accelerations of the joints from stamped positions.

    update() takes each joint state in stamp order; a stamp that does not advance leaves
    the estimate as it was, a gap over MAX_GAP restarts the filters at rest.
    """

    def __init__(self, bandwidth=DEFAULT_BANDWIDTH):
        self.bandwidth = check_bandwidth(bandwidth)
        self._velocity = DerivativeFilter(bandwidth)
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
        else:
            velocities = np.array(velocities, dtype=float)
        self.velocities = velocities
        self.accelerations = self._acceleration.step(velocities, dt)
        return self.velocities, self.accelerations


def joint_motion(stamps, positions, velocities=None, bandwidth=DEFAULT_BANDWIDTH):
    """
    Return (velocities, accelerations), each (N, n), of a recorded time series.

    The same causal filters as the estimator node, row by row, so offline and online agree.
    """
    stamps = np.asarray(stamps, dtype=float)
    positions = np.asarray(positions, dtype=float)
    motion = JointMotion(bandwidth)
    v_out = np.empty_like(positions)
    a_out = np.empty_like(positions)
    for k in range(len(stamps)):
        v, a = motion.update(stamps[k], positions[k],
                             None if velocities is None else velocities[k])
        v_out[k], a_out[k] = v, a
    return v_out, a_out
