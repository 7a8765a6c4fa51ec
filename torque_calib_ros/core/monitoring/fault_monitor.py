"""
Sensor fault monitor of the wrench estimator: which gauges can be trusted, per sample.

Two kinds of evidence, combined per sample:

- per-sensor checks that need no redundancy (sensor_checks.py): a reading far outside the
  range seen in calibration (saturation, absurd values), a reading that stops changing
  while the other gauges change (stuck), a jump far beyond the noise that no other gauge
  shares;
- the residual test of the weighted solve (residual_test.py): the windowed chi-square sum
  of r^T W r detects, each sample capped at what alone would fail; the leave-one-out sums
  say which sensor's removal restores consistency, and when several do, every candidate is
  named and none is guessed.

A named sensor is excluded from the solve (when allowed and the rest keep it determined)
and re-admitted after its prediction from the others has agreed for `hold_time`
(exclusion.py).

While the arm moves, the links' inertial loads can reach a thousand gauge sigmas, and the
model of them errs by a few percent (inertials) and by the lag of the filtered joint
accelerations: the residual and jump checks weigh their rows by the live gauge noise and
allow for both (live_noise.py), so motion is not taken for a fault; a fault is then seen
once it stands out of that allowance.

This module composes the parts.
"""
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.monitoring.exclusion import Exclusion
from torque_calib_ros.core.monitoring.live_noise import LiveNoise, LiveWeights
from torque_calib_ros.core.monitoring.monitor_result import monitor_result, TOO_FEW
from torque_calib_ros.core.monitoring.residual_test import residual_test_off, ResidualWindow
from torque_calib_ros.core.monitoring.sensor_checks import OverflowGuard, SensorChecks


@dataclass
class MonitorSettings:
    window: int = 50            # samples of the residual test (0.1 s at 500 Hz)
    hold_time: float = 1.0      # s an excluded sensor must agree before re-admission
    stuck_time: float = 0.05    # s without change (while others change) = stuck
    jump_sigma: float = 30.0    # one-sample change, in noise sigmas, that is a jump
    # Beyond the calibration range by this many of its spans: absurd. Calibration loads are
    # small; in the demo's validation (5 N pushes at poses the plan did not visit) a
    # healthy upper_arm_bend read 1.002 spans beyond. A rail inside this margin is stuck.
    range_margin: float = 3.0
    exclude_faulty: bool = True
    # Model error of the links' inertial and Coriolis loads, as a fraction of them: the
    # identified masses and CoMs are fitted on still samples, the rotational inertias are
    # the URDF's. With exact joint motion the simulated arm's row errors are 0.2 % of those
    # loads at the median, 2 % at the 90th percentile.
    dynamics_error: float = 0.03
    # Delay of the joint accelerations [s] (the causal filters'): their error is about
    # delay x the rate of change of the inertial loads. The estimator node sets it.
    motion_delay: float = 0.0

    def check(self):
        for name, low in (('window', 2), ('hold_time', 0.0), ('stuck_time', 0.0),
                          ('jump_sigma', 1.0), ('range_margin', 0.0), ('dynamics_error', 0.0),
                          ('motion_delay', 0.0)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= low):
                raise InputError(f'fault monitor: {name} must be at least {low}, got {value!r}')


class FaultMonitor:
    """Per-sample sensor checks and residual test for one WrenchEstimator."""

    def __init__(self, estimator, calibration, settings=None):
        self.settings = settings or MonitorSettings()
        self.settings.check()
        self.estimator = estimator
        self.names = [estimator.sensor_names[k] for k in estimator.usable]
        self.unknowns = 3 if estimator.force_only else 6
        # Noise of each gauge in its own units (the full-compliance fit's residual).
        self.noise = np.asarray(estimator.gauge_noise, dtype=float)
        self.residual_test_off = residual_test_off(estimator, calibration)
        # One guard for every part: an absurd reading overflows in all of them alike.
        self._guard = OverflowGuard()
        self._checks = SensorChecks(estimator, calibration, self.noise, self.settings,
                                    self._guard)
        self._window = ResidualWindow(len(self.names), self.settings.window)
        self._rows = Exclusion(estimator, self.unknowns, self.settings, self._window.reset)
        self._noise = LiveNoise(self.noise, self._guard)
        self._weights = LiveWeights(estimator, self.noise, self._noise, self.settings)
        self.reasons = {}
        self._solution = None
        self._test_solution = None   # the tests' solve of the last sample, when its own
        self.checked = 0             # samples the residual test used
        self._segment = None         # the joint stream's segment of the last sample

    samples = property(lambda self: self._guard.samples, doc='Samples seen.')
    active = property(lambda self: self._rows.active, doc='The usable sensors in the solve.')
    last_bad = property(lambda self: self._rows.last_bad, doc='When each was last faulty.')
    low = property(lambda self: self._checks.low, doc='Lowest plausible reading per gauge.')
    high = property(lambda self: self._checks.high, doc='Highest plausible reading.')

    def live_noise_ratio(self):
        """
        Each gauge's live noise over its calibration noise; None before NOISE_SAMPLES.

        Reported only: the published solve keeps the calibration's weights whatever the
        input does, and a gauge whose noise has really risen fails the residual test.
        """
        return self._noise.ratio()

    def update(self, t, readings, system, synchronous=True, segment=None, held=False):
        """
        Return the MonitorResult of one sample.

        readings: every gauge in sensor order; system: its LinearSystem (of all usable rows);
        synchronous: the joint positions are of the gauges' own instant. When not, the arm's
        motion in between is an error the noise model does not hold, so only the checks that
        need no model (range, stuck) run. segment: the joint stream's segment of the sample
        (core/model/segments.py): the live noise and the lag allowance are not carried across a
        jump between segments, where the gauges step with the pose. held: the joint
        positions are those of the last sample (the pose is held).
        """
        rows, window = self._rows, self._window
        # A copy: the last readings are kept, and the caller may reuse its array.
        z = np.array(readings, dtype=float)[self.estimator.usable_index]
        self._guard.samples += 1
        out = self._checks.out_of_range(z)
        jumped = segment != self._segment
        if jumped:
            self._segment = segment
            self._weights.restart()
        changed = self._noise.track(z, jumped, held)
        tested = self._weights.system(t, system)
        before = (set(self.reasons), rows.version)
        last_test, self._test_solution = self._test_solution, None
        bad = self._checks.check(t, z, out, changed, tested if synchronous else None,
                                 self._solution if last_test is None else last_test,
                                 rows.active)
        reasons = {k: r for k, r in self.reasons.items() if not rows.active[k] or k in bad}
        if bad:
            rows.last_bad[list(bad)] = t
            reasons.update(bad)
            for k in bad:
                rows.exclude(k)
        est = rows.solve(system)
        if est is None:
            return self._result(None, reasons, before, TOO_FEW)
        dof = rows.used - self.unknowns
        message = 'all sensors agree' if dof else 'no redundant sensor: residual test off'
        if self.residual_test_off:
            message = f'residual test off: {self.residual_test_off}'
            rows.readmit(t, bad, reasons, agree=None)
        elif est.damped:
            window.reset()
            message = 'near a singularity: residual test paused'
        elif synchronous and self._noise.warm():
            self.checked += 1
            test = est if tested is system else self.estimator.reweighed(est, tested)
            self._test_solution = test.solution
            count = window.add(*self._capped(dof, *window.stats(test,
                                                                self.estimator.all_rows)))
            if not rows.all_in():
                # An excluded sensor's reading against its prediction from the others.
                rows.readmit(t, bad, reasons, window.agreeing(count))
            # A re-admission restarted the window: its sum is then 0 and passes.
            if window.inconsistent(dof, count):
                est, message = self._isolate(t, system, est, dof, count, reasons)
        return self._result(est, reasons, before, message)

    def _capped(self, dof, total, leave_out, agree):
        """Cap one sample's statistics (ResidualWindow.capped): a seam tests replace."""
        return self._window.capped(dof, total, leave_out, agree)

    def _isolate(self, t, system, est, dof, count, reasons):
        """
        Name the sensor(s) whose removal makes an inconsistent window consistent.

        -> (the estimate to publish or None, message). Without exclusion the estimate of
        every sensor is still published (the operator's choice), with the finding.
        """
        names, window = self.names, self._window
        keep = est if not self.settings.exclude_faulty else None
        withheld = '' if keep is not None else ': nothing published'
        if dof < 2:
            return keep, ('the sensors disagree (one redundant row: the faulty one cannot be '
                          f'named){withheld}')
        candidates = window.candidates(self._rows.active, dof, count)
        if len(candidates) != 1:
            which = (', '.join(names[k] for k in candidates) if candidates
                     else 'no single sensor explains it')
            return keep, f'the sensors disagree (candidates: {which}){withheld}'
        k = candidates[0]
        reasons[k] = (f'disagrees with the other sensors (windowed residual '
                      f'{window.total(count):.0f} > {window.threshold(dof, count):.0f}; '
                      f'consistent without it)')
        self._rows.last_bad[k] = t
        self._rows.exclude(k)
        est = self._rows.solve(system)
        return est, ('a sensor disagreed and was named' if est is not None else
                     f'{names[k]} disagreed; {TOO_FEW}')

    def _result(self, est, reasons, before, message):
        """Keep this sample's suspects and solution for the next; -> its MonitorResult."""
        self.reasons = reasons
        self._solution = None if est is None else est.solution
        changed = (set(reasons), self._rows.version) != before
        return monitor_result(est, self.names, reasons, self._rows.excluded(self.names),
                              changed, message)
