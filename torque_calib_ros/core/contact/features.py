"""
What a user changes on a running arm, per sample: zero, payload, filtered output, rest check.

core/session/pipeline.py hands it every joint state, every sample the estimator modelled
(published or withheld: a zero must see the samples the fault monitor withholds) and
every published wrench. It keeps the still periods that ~/zero and ~/identify_payload
average, filters the published wrench and checks it at rest. A request that cannot be
served now is refused with the reason (Refusal).
"""
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.contact.lowpass import LowPass
from torque_calib_ros.core.contact.payload import identify_payload, Payload, static_wrenches
from torque_calib_ros.core.contact.rest_check import RestCheck
from torque_calib_ros.core.contact.still_periods import MIN_WINDOW_SAMPLES, StillPeriods
from torque_calib_ros.core.contact.tare import GaugeZero
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.stillness import STILL_VELOCITY


@dataclass
class ContactSettings:
    """The estimator node's zero, payload, filter and rest-check parameters (defaults)."""

    still_velocity: float = STILL_VELOCITY   # rad/s: slower joints are still
    zero_window: float = 0.5         # s averaged by ~/zero; a still period that long counts
    identify_periods: int = 8        # still periods ~/identify_payload fits
    filter_cutoff: float = 10.0      # Hz, of the first-order low-pass of ee_wrench_filtered
    rest_check_time: float = 3.0     # s still before the at-rest check speaks
    rest_check_threshold: float = 5.0   # its limit, in standard deviations of the wrench
    # N and N m per axis of ee_wrench_filtered: each component's magnitude less this, zero
    # within it (what contact detection on the vendors' stacks is tuned with); none: off.
    filter_deadband: tuple = (0.0,) * 6


def check_deadband(values):
    """Return a deadband as six non-negative numbers (N, N m), or raise InputError."""
    try:
        values = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        values = ()
    if len(values) != 6 or not all(np.isfinite(v) and v >= 0.0 for v in values):
        raise InputError('filter_deadband must be six non-negative numbers [fx, fy, fz, tx, '
                         f'ty, tz] (N, N m), got {list(values) or "something else"}')
    return values


def deadband(wrench, widths):
    """Each component's magnitude less its width, zero within it (a copy; none: as it is)."""
    if not any(widths):
        return wrench.copy()
    return np.sign(wrench) * np.maximum(np.abs(wrench) - np.asarray(widths), 0.0)


class Refusal(Exception):
    """A request (zero, identify) that cannot be served now; the text says why."""


class ContactFeatures:
    """Zero, payload, filter and at-rest check of one estimator."""

    def __init__(self, estimator, settings, max_gap, payload=Payload()):
        self.estimator = estimator
        self.settings = settings
        self.payload = payload
        self.periods = StillPeriods(settings.still_velocity, settings.zero_window,
                                    settings.identify_periods)
        self.rest = RestCheck(settings.rest_check_time, settings.rest_check_threshold)
        # A gap in the published wrenches longer than the inputs' staleness starts it over.
        self.filter = LowPass(settings.filter_cutoff, max_gap)
        self.zero = GaugeZero(estimator)

    def joint_state(self, t, positions, velocities, role):
        """One joint state (unwrapped positions); role: the stream's Segmenter's word on it."""
        self.periods.joint_state(t, positions, velocities, role)

    def modelled(self, arrival, positions, readings):
        """One paired sample the estimator took, published or withheld."""
        self.periods.add(arrival, positions, readings)

    def published(self, t, estimate):
        """One published wrench at time t: -> the filtered wrench, past the deadband."""
        self.rest.add(self.periods.still.still_since, estimate.wrench, estimate.covariance)
        return deadband(self.filter.update(t, estimate.wrench), self.settings.filter_deadband)

    def check_at_rest(self, now, stale_timeout, what):
        """Refuse unless fresh paired samples say the arm is still; what: the advice."""
        last = self.periods.last_sample
        if last is None:
            raise Refusal('no paired joint state and gauge sample received yet')
        age = now - last
        if age > stale_timeout:
            raise Refusal(f'the inputs are stale: the last paired sample is {age:.3f} s old '
                          f'(stale_timeout {stale_timeout:g} s)')
        still = self.periods.still
        if still.still_since is None:
            raise Refusal(f'the arm is moving ({still.speed:.3g} rad/s, still_velocity '
                          f'{still.still_velocity:g}): {what}')

    def zero_window(self, now, stale_timeout):
        """Return the still window ~/zero averages, or refuse with the reason."""
        self.check_at_rest(now, stale_timeout, 'hold it still without contact and call again')
        window = self.periods.recent()
        window_s = self.settings.zero_window
        if window is None:
            raise Refusal(f'the arm has been still for only {self.periods.still_for(now):.2f} '
                          f's; zero_window is {window_s:g} s: call again when it has been '
                          'still that long')
        if window.count < MIN_WINDOW_SAMPLES:
            raise Refusal(f'only {window.count} paired samples in the last {window_s:g} s '
                          f'(at least {MIN_WINDOW_SAMPLES} needed)')
        return window

    def measure_zero(self, window):
        """-> the new zero offsets from a still window (nothing changes yet)."""
        try:
            return self.zero.measure(window.positions, window.readings, self.payload)
        except InputError as e:
            raise Refusal(str(e)) from None

    def identify(self, now, stale_timeout):
        """Identify the payload from the recent still periods: -> PayloadFit, or refuse."""
        self.check_at_rest(now, stale_timeout, 'call it at rest, after the last still pose')
        if self.estimator.force_only:
            raise Refusal('force_only estimates no moment, so the centre of mass cannot be '
                          'identified: restart without force_only')
        try:
            return identify_payload(*static_wrenches(self.estimator,
                                                     self.periods.recent_periods()))
        except InputError as e:
            raise Refusal(str(e)) from None

    def status(self, now):
        """-> (the at-rest finding or None, the diagnostic values by key)."""
        still_since = self.periods.still.still_since
        zero = self.zero
        values = {
            'payload_mass_kg': f'{self.payload.mass:.6g}',
            'payload_com_m': str(list(self.payload.com)),
            'zero_offsets': (zero.text() if zero.offsets.any()
                             else 'none (calibration biases)'),
            'still_for_s': f'{self.periods.still_for(now):.2f}',
            'still_periods': len(self.periods.recent_periods()),
            'rest_wrench_sigma': f'{self.rest.distance():.3g}',
        }
        return self.rest.finding(now, still_since), values
