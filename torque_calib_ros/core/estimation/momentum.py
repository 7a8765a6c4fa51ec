"""
The causal estimators of a moving arm: how the links' loads meet the gauges in time.

Every row of A F = y is affine in the joint accelerations: y = y0(q, v, z) - B(q) qdd,
where y0 holds the reading, the weight, the Coriolis and centrifugal loads, the friction
and the offsets. A live estimator never has qdd, only a filtered derivative, which lags.

- INVERSE_DYNAMICS: qdd is the joint-motion filter's derivative of the velocities
  (core/model/joint_motion.py) and everything else is as measured. No delay for a contact,
  but the inertial term lags the rest by the filter's 2 / w: a fast move reads a phantom.
- CONSISTENT: every term through one critically damped second-order low-pass
  H = w^2 / (s + w)^2. The inertial term in momentum form needs no acceleration:
  B qdd = d/dt (B v) - (dB/dt) v, so H[B qdd] = sH[p] - H[(dB/dt) v] with p = B(q) v, the
  rows' share of the links' generalised momentum, and sH[p] the same filter stage's own
  derivative. H[y] = H[y0 + (dB/dt) v] - sH[p], exact at any speed: no lag mismatch.
- OBSERVER: De Luca's momentum observer (2003), the same with the first-order
  H = K / (s + K): sH[p] = K (p - H[p]) passes the velocities' noise times K B.

F is then solved from the filtered rows with the current pose's A. Each filter is
discretised exactly for its step's own dt with inputs linear between samples, as the
joint-motion filters are. The outputs' 50 % delay and rise for a contact step are measured
on a synthetic step (core/session/step_test.py); docs/dynamics.md has the trade-off.
"""
import math

import numpy as np

from torque_calib_ros.core.compiled import kernel
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.sensor_rows import system_one
from torque_calib_ros.core.model.joint_motion import filter_step
from torque_calib_ros.core.model.robot import point_mass_wrench

INVERSE_DYNAMICS, CONSISTENT, OBSERVER = 'inverse_dynamics', 'consistent', 'observer'
ESTIMATORS = (INVERSE_DYNAMICS, CONSISTENT, OBSERVER)
MOMENTUM_FORMS = (CONSISTENT, OBSERVER)
# Hz: w = 2 pi x this. 20 Hz puts the consistent filter's 50 % delay for a contact at 13 ms.
DEFAULT_ESTIMATOR_BANDWIDTH = 20.0
# s: the step along the velocities over which dB/dt v is differenced (B is smooth in q).
DIFFERENCE_STEP = 1e-5


def check_estimator(name, bandwidth):
    """Refuse an unknown estimator or a bandwidth that is not a positive number of Hz."""
    if name not in ESTIMATORS:
        raise InputError(f'estimator must be one of {", ".join(ESTIMATORS)}, got {name!r}')
    if not (np.isfinite(bandwidth) and bandwidth > 0):
        raise InputError(f'estimator_bandwidth must be a positive number of Hz, '
                         f'got {bandwidth}')
    return name, float(bandwidth)


def momentum_terms(estimator, system, positions, velocities=None, accelerations=None,
                   payload=None):
    """
    One sample's rows in momentum form: -> (rest, p), each (m,).

    estimator: core.estimation.estimation.WrenchEstimator; system: its LinearSystem of the
    sample at these joint velocities and accelerations (None: still), y = y0 - B qdd.
    p = B(q) v, what a joint acceleration v would take out of the rows; rest = y0 +
    (dB/dt) v, dB/dt differenced along the velocities. Still (or dynamics static): p = 0
    and rest = y.
    """
    if estimator.dynamics != 'full' or velocities is None:
        return system.y, np.zeros(len(system.y))
    q, v = np.asarray(positions, dtype=float), np.asarray(velocities, dtype=float)
    y0 = system.y if accelerations is None else system.y + _momentum(estimator, q, np.asarray(
        accelerations, dtype=float), payload)
    p = _momentum(estimator, q, v, payload)
    change = (_momentum(estimator, q + DIFFERENCE_STEP * v, v, payload) - p) / DIFFERENCE_STEP
    return y0 + change, p


def _momentum(e, q, v, payload):
    """B(q) v of every usable row: the rows' change for a joint acceleration v, reversed."""
    a, _, dynamic, ee = system_one(*e.chain, e.rows, np.zeros(len(e.rows)), q, np.zeros(len(q)), v,
                                   True)
    p = -dynamic
    if payload is not None and payload.mass:
        # The payload's share: its inertial force for that acceleration (no velocity).
        moving = point_mass_wrench(payload.mass, payload.com, e.robot.gravity, ee[:3], ee[4:])
        still = point_mass_wrench(payload.mass, payload.com, e.robot.gravity, ee[:3],
                                  np.zeros((3, 3)))
        p = p + a @ (moving - still)
    return p


@kernel
def first_order_step(y, u0, u, dt, k):
    """
    Advance y' = k (u - y) (in place, per row) by dt with u ramping from u0 to u.

    A ramp u0 + r t is followed at y = u - r / k; the rest decays by e^{-k dt}. u0 becomes u.
    """
    e = math.exp(-k * dt)
    for j in range(len(u)):
        r = (u[j] - u0[j]) / dt
        y[j] = u[j] - r / k + e * (y[j] - (u0[j] - r / k))
        u0[j] = u[j]


class MomentumFilter:
    """
    The filtered rows H[y] of a momentum form, one sample after another (see the module).

    kind: CONSISTENT or OBSERVER; bandwidth [Hz]: w (or K) = 2 pi bandwidth. step() takes
    each sample's y0 + (dB/dt) v and p; restart() starts over on the next sample (a new
    segment of the joint stream, a gap), from rest: the sample's rows as they are.
    """

    def __init__(self, kind, bandwidth):
        self.kind, self.bandwidth = check_estimator(kind, bandwidth)
        if kind not in MOMENTUM_FORMS:
            raise InputError(f'{kind} is not a momentum form')
        self.w = 2.0 * math.pi * self.bandwidth
        self._t = None
        self._state = None

    def restart(self):
        """Start over at the next sample, at rest there."""
        self._t = None

    def step(self, t, rest, p):
        """
        -> H[y] at time t from rest = y0 + (dB/dt) v and p = B v (rows): H[rest] - sH[p].

        A sample whose time does not advance leaves the filters as they were.
        """
        if self._t is None:
            # At rest on the first sample: each stage's x1 and input its own, x2 zero.
            self._state = [rest.copy(), np.zeros_like(rest), rest.copy(),
                           p.copy(), np.zeros_like(p), p.copy()]
            self._t = t
        elif t > self._t:
            dt, self._t = t - self._t, t
            s = self._state
            if self.kind == CONSISTENT:
                filter_step(s[0], s[1], s[2], rest, dt, self.w, True)
                filter_step(s[3], s[4], s[5], p, dt, self.w, True)
            else:
                first_order_step(s[0], s[2], rest, dt, self.w)
                first_order_step(s[3], s[5], p, dt, self.w)
        s = self._state
        # sH[p]: the second-order stage's own derivative; K (p - H[p]) at first order.
        rate = s[4] if self.kind == CONSISTENT else self.w * (p - s[3])
        return s[0] - rate
