"""
Sensor fault monitor of the wrench estimator: which gauges can be trusted, per sample.

Two kinds of evidence, combined per sample:

- per-sensor checks that need no redundancy: a reading far outside the range seen in
  calibration (saturation, absurd values), a reading that stops changing while the other
  gauges change (stuck), a jump far beyond the noise that no other gauge shares;
- the residual test of the weighted solve: with m rows and n unknowns, r^T W r follows
  chi-square with m - n degrees of freedom while every sensor is healthy. Summed over a
  short window, each sample counting for at most what alone would fail (so one sample the
  model cannot explain does not trip it), it detects; the leave-one-out sums
  (a generalized likelihood ratio per sensor, r_i^2 / P_ii removed) say which sensor's
  removal restores consistency. Over a window in which the arm moves the fault signatures
  of different sensors separate; when several removals restore consistency, every
  candidate is named and none is guessed.

A named sensor is excluded from the solve (when allowed and the rest keep it determined)
and re-admitted after its prediction from the others has agreed for `hold_time`.

While the arm moves, the links' inertial loads can reach a thousand gauge sigmas, and the
model of them errs by a few percent (inertials) and by the lag of the filtered joint
accelerations: the residual and jump checks allow for both (see _live_system), so motion
is not taken for a fault; a fault is then seen once it stands out of that allowance.
"""
import contextlib
from dataclasses import dataclass, field
import math
from statistics import NormalDist
from typing import Dict, Tuple

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import LinearSystem, NOMINAL

# False-alarm probability of one windowed test. Tested at every sample (500-1000 per
# second, strongly correlated windows): 1e-9 keeps a clean hour free of alarms.
FALSE_ALARM = 1e-9
# A solve whose geometric condition exceeds this is no longer determined by its rows.
DETERMINED_CONDITION = 1e6
# A reading that changed by less than this fraction of its noise has not changed.
STUCK_FRACTION = 1e-3
# Gauges that must have changed meanwhile for a quiet one to count as stuck.
STUCK_WITNESSES = 2
# Other rows off the last wrench by more than this many sigmas: a shared jump (a contact).
SHARED_JUMP_SIGMA = 6.0
TOO_FEW = 'too few trustworthy sensors to determine the wrench: nothing published'
# The residual test needs a model that explains the readings to their noise: the paper's
# 5-parameter model within this factor of the full compliance fit's residual.
MODEL_FIT_RATIO = 1.5
# Live gauge noise: running mean of squared second differences (white noise: 6 sigma^2; the
# arm's smooth motion adds little at the sample rates of joint torque sensing) over about
# this many samples, each value clipped at NOISE_CLIP current variances so a jump does not
# inflate it. Calibration samples are averages, so their residual understates the noise of
# a single live sample; the live noise is never taken below it.
NOISE_SAMPLES = 500
NOISE_WARMUP = 100   # samples before the residual test starts
NOISE_CLIP = 25.0
# Without a calibration range: readings this many noise sigmas from the bias are absurd.
NO_RANGE_SIGMA = 1e6
# The rate of change of the links' inertial loads is followed by an envelope that decays
# with this time constant [s]: a lagging acceleration errs after the rate has peaked too.
LAG_ENVELOPE_TIME = 0.05
# The lag error against delay x rate, in the moves of the simulated validation: 1.1 at the
# 90th percentile (docs/reliability.md, "A moving arm hides small faults").
LAG_FACTOR = 1.5
# Variance ratio (tests' / solve's) below which every row's sigma is within 1 %.
SAME_TEST_SOLVE = 1.02


def chi2_threshold(dof, false_alarm=FALSE_ALARM):
    """
    Upper quantile of chi-square(dof), Wilson-Hilferty (no scipy on the sample path).

    Accurate to a few percent for dof >= 10 and conservative (too high) below, where the
    windowed test seldom lives.
    """
    z = NormalDist().inv_cdf(1.0 - false_alarm)
    k = np.asarray(dof, dtype=float)
    return k * (1.0 - 2.0 / (9.0 * k) + z * np.sqrt(2.0 / (9.0 * k)))**3


def reading_range(calibration, usable):
    """(low, high) gauge readings seen in calibration per usable sensor; NaN when unknown."""
    ranges = [calibration.sensors[k].reading_range for k in usable]
    return tuple(np.array([np.nan if r is None else r[j] for r in ranges]) for j in (0, 1))


def residual_test_off(estimator, calibration):
    """Say why the residual of this estimator's model is not chi-square; None when it is."""
    if estimator.model == NOMINAL:
        return 'the nominal model ignores the crosstalk'
    if estimator.model != 'actual_frame':
        return None
    misfit = [s.spec.name for s in (calibration.sensors[k] for k in estimator.usable)
              if s.residual_rms_actual_frame > MODEL_FIT_RATIO * s.residual_rms]
    if misfit:
        return (f'the actual_frame model does not fit {", ".join(misfit)} to its noise '
                '(axial sensitivity): use the compliance model')
    return None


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


@dataclass
class MonitorResult:
    publish: bool                      # the estimate may be published
    estimate: object                   # the WrenchEstimate to publish (re-solved if needed)
    suspects: Dict[str, str] = field(default_factory=dict)   # name -> reason in words
    excluded: Tuple[str, ...] = ()
    changed: bool = False              # suspects or exclusions changed at this sample
    message: str = 'all sensors agree'


class FaultMonitor:
    """Per-sample sensor checks and residual test for one WrenchEstimator."""

    def __init__(self, estimator, calibration, settings=None):
        self.settings = settings or MonitorSettings()
        self.settings.check()
        self.estimator = estimator
        self.names = [estimator.sensor_names[k] for k in estimator.usable]
        self.unknowns = 3 if estimator.force_only else 6
        m = len(self.names)
        # Noise of each gauge in its own units (the full-compliance fit's residual).
        self.noise = np.asarray(estimator.gauge_noise, dtype=float)
        lo, hi = reading_range(calibration, estimator.usable)
        span = np.maximum(hi - lo, self.noise)
        margin = self.settings.range_margin * span
        self.low = np.where(np.isfinite(lo), lo - margin, estimator.bias - NO_RANGE_SIGMA
                            * self.noise)
        self.high = np.where(np.isfinite(hi), hi + margin, estimator.bias + NO_RANGE_SIGMA
                             * self.noise)
        # One test on the sample path: |z - mid| > half is outside [low, high].
        self._mid, self._half = (self.high + self.low) / 2.0, (self.high - self.low) / 2.0
        self.residual_test_off = residual_test_off(estimator, calibration)
        n = self.settings.window
        self._thresholds = {dof: chi2_threshold(np.arange(1, n + 1) * dof)
                            for dof in range(1, m)}
        self.active = np.ones(m, dtype=bool)
        self._used = m          # active.sum(), kept with every change of active
        self._version = 0       # counts the changes of active
        self.last_bad = np.full(m, -np.inf)
        self.reasons = {}
        self._unchanged = STUCK_FRACTION * self.noise
        self._solution = None
        self._test_solution = None   # the tests' solve of the last sample, when its own
        self.samples = self.checked = 0   # samples seen, and those the residual test used
        self._last = None                 # the last readings and their change before
        self._last_diff = None
        # Row units per gauge unit (1 for the compliance model, 1 / gamma for actual_frame).
        self._row_per_gauge_squared = (estimator.sigma / self.noise)**2
        self._absurd_until = -1
        self._noise_var = self.noise**2
        self._floor_var = self.noise**2
        self._published_var = estimator.sigma**2
        self._segment = None        # the joint stream's segment of the last sample
        self._noise_count = 0
        self._last_change = np.full(m, np.nan)
        self._dynamic = None        # (t, the last system's dynamic part)
        self._lag_rate = np.zeros(m)
        self._no_error = np.zeros(m)
        self._reset_window()

    def live_noise_ratio(self):
        """
        Each gauge's live noise over its calibration noise; None before NOISE_SAMPLES.

        Reported only: the published solve keeps the calibration's weights whatever the
        input does, and a gauge whose noise has really risen fails the residual test.
        """
        if self._noise_count < NOISE_SAMPLES:
            return None
        return np.sqrt(self._noise_var / self._floor_var)

    def _reset_window(self):
        m, n = len(self.names), self.settings.window
        self._total = np.zeros(n)
        self._leave_out = np.zeros((n, m))
        self._agree = np.zeros((n, m))
        self._count = 0

    def _track(self, z, jumped, held):
        """
        Update the live noise and the change of each gauge with z; -> changed (bool, m).

        The noise is a running mean (see NOISE_SAMPLES) within a segment of the joint
        stream, never across a jump (`jumped`: the pose jumped since the last sample),
        where the gauges step with the load: of squared first differences while the pose
        is held (`held`: the same joint positions as the last sample, so only noise
        changes the gauges; 2 sigma^2), else of squared second differences (6 sigma^2).
        changed is a change beyond STUCK_FRACTION of the noise since the last sample.
        """
        last = self._last
        self._last = z
        if last is None:
            return None
        with self._quiet_overflow():
            diff = z - last
            if not jumped and (held or self._last_diff is not None):
                var = self._noise_var
                if held:
                    d2 = diff * diff
                    d2 *= 0.5
                else:
                    d2 = diff - self._last_diff
                    d2 *= d2
                    d2 *= 1.0 / 6.0
                if self.samples <= self._absurd_until:
                    d2 = np.where(np.isfinite(d2), d2, var)
                if self._noise_count >= NOISE_WARMUP:
                    np.minimum(d2, NOISE_CLIP * var, out=d2)
                d2 -= var
                d2 *= max(1.0 / (self._noise_count + 1), 1.0 / NOISE_SAMPLES)
                var += d2
                self._noise_count += 1
            self._last_diff = None if jumped else diff
            return np.abs(diff) > self._unchanged

    def _live_system(self, t, system):
        """
        -> the system weighted for the tests (residual, jump): the published one may serve.

        The published solve weighs each row by the calibration's noise, which no input can
        corrupt (core/estimation.py). The tests weigh it by the live gauge noise (never
        below the calibration's: its samples were averages) and add, while the arm moves,
        the error of its inertial load in quadrature: dynamics_error of that load, and
        LAG_FACTOR x motion_delay x its rate of change (an envelope of it). The tests need
        their own solve: the published one spreads a large row's model error over the
        others' residuals.
        """
        live = np.maximum(self._noise_var, self._floor_var)
        live *= self._row_per_gauge_squared
        dynamic = system.dynamic
        if dynamic is None:
            self._dynamic = None
            model = live
        else:
            model = dynamic * self.settings.dynamics_error
            model *= model
            model += live
            previous = self._dynamic
            self._dynamic = (t, dynamic)
            if previous is not None and t > previous[0] and self.settings.motion_delay > 0.0:
                dt = t - previous[0]
                rate = np.abs(dynamic - previous[1])
                rate *= 1.0 / dt
                envelope = self._lag_rate
                envelope *= math.exp(-dt / LAG_ENVELOPE_TIME)
                np.maximum(envelope, rate, out=envelope)
                lag = envelope * (LAG_FACTOR * self.settings.motion_delay)
                lag *= lag
                model += lag
            else:
                self._lag_rate.fill(0.0)
        if not (model > self._published_var * SAME_TEST_SOLVE).any():
            # Every row's test sigma within 1 % of the published one: its solve will do.
            return system
        return LinearSystem(system.kin, system.a, system.y, np.sqrt(model), dynamic)

    def _threshold(self, dof, count):
        return self._thresholds[dof][count - 1]

    def _sensor_checks(self, t, z, out, changed, system, last_test):
        """Per-sensor faults of this sample that need no redundancy: index -> reason."""
        s = self.settings
        bad = {}
        for k in np.flatnonzero(out) if out is not None else ():
            bad[k] = (f'reading {z[k]:.6g} outside the range seen in calibration '
                      f'[{self.low[k]:.6g}, {self.high[k]:.6g}] (saturated or absurd)')
        if changed is None:
            self._last_change.fill(t)
            return bad
        if changed.all():
            # Every gauge changed: none can be stuck (the usual case with gauge noise).
            self._last_change.fill(t)
        else:
            self._last_change[changed] = t
            self._stuck(t, z, out, bad)
        last = self._solution if last_test is None else last_test
        if last is not None and system is not None:
            # Each row against the previous wrench at this pose: the arm's motion is in the
            # model, a real contact moves several rows, a jumping gauge only its own.
            with self._quiet_overflow():
                surprise = system.y - system.a.dot(last)
                surprise /= system.sigma
                np.abs(surprise, out=surprise)
            if surprise.max() > s.jump_sigma:
                jumped = surprise > s.jump_sigma
                if jumped.sum() == 1 and np.sum(surprise > SHARED_JUMP_SIGMA) == 1:
                    k = int(np.argmax(jumped))
                    bad.setdefault(k, f'jumped by {surprise[k]:.0f} sigma while the other '
                                      'gauges agree with the last wrench')
        return bad

    def _stuck(self, t, z, out, bad):
        """Add the gauges quiet for stuck_time while enough trusted others changed."""
        s = self.settings
        if t - self._last_change.min() < s.stuck_time:
            return
        quiet = t - self._last_change >= s.stuck_time
        # Witnesses of change: gauges still trusted (in range, in the solve), so one faulty
        # gauge cannot make its quiet neighbours look stuck.
        witness = self.active if out is None else self.active & ~out
        for k in np.flatnonzero(quiet):
            others = np.sum(witness & (self._last_change > self._last_change[k]))
            if others >= STUCK_WITNESSES:
                bad.setdefault(k, f'reading stuck at {z[k]:.6g} for '
                                  f'{t - self._last_change[k]:.3f} s while {others} other '
                                  'gauges change')

    def _residual_stats(self, est):
        """Per-sample chi-square statistic, leave-one-out statistics, excluded rows' errors."""
        sys_, act = est.system, est.active
        aw = sys_.a / sys_.sigma[:, None]
        with self._quiet_overflow():   # an absurd excluded reading gives inf: disagrees
            r = sys_.y - sys_.a.dot(est.solution)
            r /= sys_.sigma
            r *= r
        leverage = (aw.dot(est.solution_covariance) * aw).sum(axis=1)
        if act is self.estimator.all_rows or act.all():
            total = float(r.sum())
            leverage -= 1.0
            np.minimum(leverage, -1e-12, out=leverage)
            r /= leverage
            r += total
            return total, r, self._no_error
        total = float(r[act].sum())
        leave_out = np.where(act, total - r / np.maximum(1.0 - leverage, 1e-12), 0.0)
        with self._quiet_overflow():
            agree = np.where(act, 0.0, r / (1.0 + leverage))
        return total, leave_out, agree

    def _capped(self, dof, total, leave_out, agree):
        """
        Cap one sample's statistics at their single-sample thresholds.

        Healthy noise reaches them once in 1 / FALSE_ALARM samples. The first sample after
        a step of the joint accelerations exceeds them many times over (its velocity has
        hardly changed, so the filtered acceleration and the lag allowance do not know yet):
        capped, it cannot carry the windowed sum alone, while a fault that stays fills the
        window within 2 to 4 samples (docs/reliability.md, "Acceleration steps").
        """
        if dof >= 1:
            total = min(total, self._threshold(dof, 1))
            if dof >= 2:
                np.minimum(leave_out, self._threshold(dof - 1, 1), out=leave_out)
        if agree is not self._no_error:
            agree = np.minimum(agree, self._threshold(1, 1))
        return total, leave_out, agree

    def _quiet_overflow(self):
        """Absurd readings (1e300) overflow on squaring: expected then, and caught as such."""
        if self.samples <= self._absurd_until:
            return np.errstate(over='ignore', invalid='ignore')
        return contextlib.nullcontext()

    def update(self, t, readings, system, synchronous=True, segment=None, held=False):
        """
        Return the MonitorResult of one sample.

        readings: every gauge in sensor order; system: its LinearSystem (of all usable rows);
        synchronous: the joint positions are of the gauges' own instant. When not, the arm's
        motion in between is an error the noise model does not hold, so only the checks that
        need no model (range, stuck) run. segment: the joint stream's segment of the sample
        (core/segments.py): the live noise and the lag allowance are not carried across a
        jump between segments, where the gauges step with the pose. held: the joint
        positions are those of the last sample (the pose is held).
        """
        s = self.settings
        # A copy: the last readings are kept, and the caller may reuse its array.
        z = np.array(readings, dtype=float)[self.estimator.usable_index]
        self.samples += 1
        out = np.abs(z - self._mid) > self._half
        if out.any():
            # Its square overflows until it has left the last readings kept.
            self._absurd_until = self.samples + 3
        else:
            out = None
        jumped = segment != self._segment
        if jumped:
            self._segment = segment
            self._dynamic = None
        changed = self._track(z, jumped, held)
        tested = self._live_system(t, system)
        before = (set(self.reasons), self._version)
        last_test, self._test_solution = self._test_solution, None
        bad = self._sensor_checks(t, z, out, changed, tested if synchronous else None,
                                  last_test)
        reasons = {k: r for k, r in self.reasons.items() if not self.active[k] or k in bad}
        if bad:
            self.last_bad[list(bad)] = t
            reasons.update(bad)
            for k in bad:
                self._exclude(k)
        est = self._solve(system)
        if est is None:
            return self._result(None, reasons, before, TOO_FEW)
        dof = self._used - self.unknowns
        message = 'all sensors agree' if dof else 'no redundant sensor: residual test off'
        if self.residual_test_off:
            message = f'residual test off: {self.residual_test_off}'
            self._readmit(t, bad, reasons, agree=None)
        elif est.damped:
            self._reset_window()
            message = 'near a singularity: residual test paused'
        elif synchronous and self._noise_count >= NOISE_WARMUP:
            self.checked += 1
            test = est if tested is system else self.estimator.reweighed(est, tested)
            self._test_solution = test.solution
            total, leave_out, agree = self._capped(dof, *self._residual_stats(test))
            n = s.window
            k = self._count % n
            self._total[k], self._leave_out[k], self._agree[k] = total, leave_out, agree
            self._count += 1
            count = min(self._count, n)
            if self._used < len(self.names):
                # An excluded sensor's reading against its prediction from the others.
                self._readmit(t, bad, reasons, self._agree[:count].sum(axis=0)
                              <= self._threshold(1, count))
            if dof >= 1 and self._total[:count].sum() > self._threshold(dof, count):
                est, message = self._isolate(t, system, est, dof, count, reasons)
        return self._result(est, reasons, before, message)

    def _readmit(self, t, bad, reasons, agree):
        """Re-admit excluded sensors clear of faults (and agreeing, when known) for hold_time."""
        if self._used == len(self.names):
            return
        for j in np.flatnonzero(~self.active):
            if j in bad or (agree is not None and not agree[j]):
                self.last_bad[j] = t
            elif t - self.last_bad[j] >= self.settings.hold_time:
                self.active[j] = True
                self._used += 1
                self._version += 1
                reasons.pop(j, None)
                self._reset_window()

    def _isolate(self, t, system, est, dof, count, reasons):
        """
        Name the sensor(s) whose removal makes an inconsistent window consistent.

        -> (the estimate to publish or None, message). Without exclusion the estimate of
        every sensor is still published (the operator's choice), with the finding.
        """
        names = self.names
        keep = est if not self.settings.exclude_faulty else None
        withheld = '' if keep is not None else ': nothing published'
        if dof < 2:
            return keep, ('the sensors disagree (one redundant row: the faulty one cannot be '
                          f'named){withheld}')
        limit = self._threshold(dof - 1, count)
        sums = self._leave_out[:count].sum(axis=0)
        candidates = [k for k in np.flatnonzero(self.active) if sums[k] <= limit]
        if len(candidates) != 1:
            which = (', '.join(names[k] for k in candidates) if candidates
                     else 'no single sensor explains it')
            return keep, f'the sensors disagree (candidates: {which}){withheld}'
        k = candidates[0]
        reasons[k] = (f'disagrees with the other sensors (windowed residual '
                      f'{self._total[:count].sum():.0f} > {self._threshold(dof, count):.0f}; '
                      f'consistent without it)')
        self.last_bad[k] = t
        self._exclude(k)
        est = self._solve(system)
        return est, ('a sensor disagreed and was named' if est is not None else
                     f'{names[k]} disagreed; {TOO_FEW}')

    def _exclude(self, k):
        if self.settings.exclude_faulty and self.active[k]:
            self.active[k] = False
            self._used -= 1
            self._version += 1
            self._reset_window()

    def _solve(self, system):
        """Solve on the active rows; None when they no longer determine the wrench."""
        if self._used < self.unknowns:
            return None
        # The estimate keeps its mask: a copy, unless it is all rows (the estimator's own).
        est = self.estimator.solve(system, None if self._used == len(self.names)
                                   else self.active.copy())
        return None if est.condition > DETERMINED_CONDITION else est

    def _result(self, est, reasons, before, message):
        self.reasons = reasons
        self._solution = None if est is None else est.solution
        suspects = {self.names[k]: r for k, r in sorted(reasons.items())} if reasons else {}
        excluded = (() if self._used == len(self.names) else
                    tuple(self.names[k] for k in np.flatnonzero(~self.active)))
        changed = (set(reasons), self._version) != before
        if est is not None and suspects and not excluded:
            message = 'suspect sensors still used (exclude_faulty is false)'
        elif est is not None and excluded:
            message = f'excluded: {", ".join(excluded)}; the others determine the wrench'
        return MonitorResult(est is not None, est, suspects, excluded, changed, message)
