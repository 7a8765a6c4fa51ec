"""
Sensor fault monitor of the wrench estimator: which gauges can be trusted, per sample.

Two kinds of evidence, combined per sample:

- per-sensor checks that need no redundancy (sensor_checks.py): a reading far outside the
  range seen in calibration (saturation, absurd values), a reading that stops changing
  while the other gauges change (stuck), a jump far beyond the noise that no other gauge
  shares;
- the residual test of the weighted solve (residual_test.py): the windowed chi-square sum
  of r^T W r detects, each sample capped at what alone would fail; hypotheses over every
  usable sensor, excluded ones included, leaving out one (or, with three redundant rows,
  two) say which removal restores consistency (isolation.py), and when several do, every
  candidate is named and none is guessed.

A named sensor is excluded from the solve (when allowed and the rest keep it determined)
and re-admitted once it has been in the consistent set the window supports for
`hold_time` (exclusion.py): a new fault on another sensor, named meanwhile, does not keep
it out. The estimate is published when the sensors in the solve lie within a consistent
set (or no redundant row is left to test them); `~/zero` re-bases it all (`rebase`).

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
from torque_calib_ros.core.monitoring.isolation import Isolator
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

    def check(self):
        for name, low in (('window', 2), ('hold_time', 0.0), ('stuck_time', 0.0),
                          ('jump_sigma', 1.0), ('range_margin', 0.0),
                          ('dynamics_error', 0.0)):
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
        self._window = ResidualWindow(len(self.names), self.settings.window, self.unknowns)
        self._rows = Exclusion(estimator, self.unknowns, self.settings)
        self._isolator = Isolator(estimator, self._window, self._rows, self.names,
                                  self.unknowns)
        self._noise = LiveNoise(self.noise, self._guard)
        self._weights = LiveWeights(estimator, self.noise, self._noise, self.settings)
        self.reasons = {}
        self._lasting = set()        # the last sample's lasting per-sensor faults
        self._solution = None
        self._test_solution = None   # the tests' solve of the last sample, when its own
        self.checked = 0             # samples the residual test used
        self._segment = None         # the joint stream's segment of the last sample

    samples = property(lambda self: self._guard.samples, doc='Samples seen.')
    active = property(lambda self: self._rows.active, doc='The usable sensors in the solve.')
    last_bad = property(lambda self: self._rows.last_bad, doc='When each was last faulty.')
    low = property(lambda self: self._checks.low, doc='Lowest plausible reading per gauge.')
    high = property(lambda self: self._checks.high, doc='Highest plausible reading.')

    def rebase(self):
        """
        Start again on a re-based model (a new zero): exclusions, window and noise.

        What was excluded or summed was judged against the old biases; after a zero that
        corrects them, none of it holds. A gauge whose own check still fails (stuck, out of
        range) is out again at its next sample.
        """
        self._rows.restart()
        self._window.reset()
        self._noise = LiveNoise(self.noise, self._guard)
        self._weights = LiveWeights(self.estimator, self.noise, self._noise, self.settings)
        self.reasons = {}
        self._solution = self._test_solution = None

    def live_noise_ratio(self):
        """
        Each gauge's live noise over its calibration noise; None before NOISE_SAMPLES.

        Reported only: the published solve keeps the calibration's weights whatever the
        input does, and a gauge whose noise has really risen fails the residual test.
        """
        return self._noise.ratio()

    def update(self, t, readings, system, synchronous=True, segment=None, held=False,
               motion_delay=0.0):
        """
        Return the MonitorResult of one sample.

        readings: every gauge in sensor order; system: its LinearSystem (of all usable rows);
        synchronous: the joint positions are of the gauges' own instant. When not, the arm's
        motion in between is an error the noise model does not hold, so only the checks that
        need no model (range, stuck) run. segment: the joint stream's segment of the sample
        (core/model/segments.py): the live noise and the lag allowance are not carried across a
        jump between segments, where the gauges step with the pose. held: the joint
        positions are those of the last sample (the pose is held). motion_delay: of the
        joint accelerations behind the joint states [s] (the causal filters'): their error
        is about that delay x the rate of change of the inertial loads.
        """
        rows = self._rows
        # A copy: the last readings are kept, and the caller may reuse its array.
        z = np.array(readings, dtype=float)[self.estimator.usable_index]
        self._guard.samples += 1
        out = self._checks.out_of_range(z)
        jumped = segment != self._segment
        if jumped:
            self._segment = segment
            self._weights.restart()
        changed = self._noise.track(z, jumped, held)
        tested = self._weights.system(t, system, motion_delay)
        before = (set(self.reasons), rows.version)
        last_test, self._test_solution = self._test_solution, None
        bad = self._checks.check(t, z, out, changed, tested if synchronous else None,
                                 self._solution if last_test is None else last_test,
                                 rows.active)
        reasons = {k: r for k, r in self.reasons.items() if not rows.active[k] or k in bad}
        ended = [k for k in self._lasting if k not in bad]
        self._lasting = self._checks.lasting
        if ended:
            # A gauge's own fault ended (it moves again, back in range): its samples in the
            # window fit no hypothesis that keeps it, nor, with a new fault elsewhere, any
            # other; the window starts again on the new pattern of faults.
            self._window.reset()
            rows.recovered[ended] = ~rows.active[ended]
        if bad:
            rows.last_bad[list(bad)] = t
            reasons.update(bad)
            for k in bad:
                rows.exclude(k)
        est, version = rows.solve(system), rows.version
        found, message = None, None
        if self.residual_test_off or self._window.dof < 1:
            message = (f'residual test off: {self.residual_test_off}' if self.residual_test_off
                       else 'no redundant sensor: residual test off')
            rows.readmit(t, bad, reasons, None)
        elif synchronous and self._noise.warm():
            test = self._isolator.test_solve(est, system, tested, out)
            if test is None:
                message = TOO_FEW
            elif test.damped:
                self._window.reset()
                message = 'near a singularity: residual test paused'
            else:
                found = self._isolator.isolate(t, test, bad, reasons, self._capped)
                self.checked += 1
                message = found.message
                if rows.version != version:
                    est = rows.solve(system)
        if est is None:
            return self._result(None, reasons, before, TOO_FEW)
        if found is not None:
            # The jump check's next reference: the tests' solve of the rows in use.
            self._test_solution = (test if test.active is est.active else est
                                   if tested is system else
                                   self.estimator.reweighed(est, tested)).solution
            # Rows in use outside any consistent set, and redundant enough to be tested.
            if (found.left_out is None and self.settings.exclude_faulty
                    and rows.used > self.unknowns):
                return self._result(None, reasons, before, f'{message}: nothing published')
        return self._result(est, reasons, before, message or 'all sensors agree')

    def _capped(self, dof, *stats):
        """Cap one sample's statistics (ResidualWindow.capped): a seam tests replace."""
        # dof is unused here; it stays for the seam's signature (the tests' replacement).
        return self._window.capped(*stats)

    def _result(self, est, reasons, before, message):
        """Keep this sample's suspects and solution for the next; -> its MonitorResult."""
        self.reasons = reasons
        self._solution = None if est is None else est.solution
        changed = (set(reasons), self._rows.version) != before
        return monitor_result(est, self.names, reasons, self._rows.excluded(self.names),
                              changed, message)
