"""
Live gauge noise within a segment of the joint stream, and the tests' row weights from it.

LiveNoise follows each gauge's noise variance as a running mean of squared differences of
its readings: first differences while the pose is held (only noise changes the gauges:
2 sigma^2), second differences while the arm moves (its smooth motion cancels to first
order at joint torque sensing rates: 6 sigma^2), never across a jump between segments,
where the gauges step with the pose. The same differences say which gauges changed at all,
the evidence of the stuck check.

LiveWeights gives the residual and jump tests their row sigmas: the live noise (never below
the calibration's, whose samples were averages) and, while the arm moves, the model error
of the links' inertial loads and the lag of the filtered joint accelerations, so that
motion is not taken for a fault. The published solve keeps the calibration's weights, which
no input can corrupt (core/estimation/estimation.py).
"""
import math

import numpy as np

from torque_calib_ros.core.compiled import kernel
from torque_calib_ros.core.estimation.estimation import LinearSystem

# A reading that changed by less than this fraction of its noise has not changed.
STUCK_FRACTION = 1e-3
# Live gauge noise: running mean of squared second differences (white noise: 6 sigma^2; the
# arm's smooth motion adds little at the sample rates of joint torque sensing) over about
# this many samples, each value clipped at NOISE_CLIP current variances so a jump does not
# inflate it. Calibration samples are averages, so their residual understates the noise of
# a single live sample; the live noise is never taken below it.
NOISE_SAMPLES = 500
NOISE_WARMUP = 100   # samples before the residual test starts
NOISE_CLIP = 25.0
# The rate of change of the links' inertial loads is followed by an envelope that decays
# with this time constant [s]: a lagging acceleration errs after the rate has peaked too.
LAG_ENVELOPE_TIME = 0.05
# The lag error against delay x rate, in the moves of the simulated validation: 1.1 at the
# 90th percentile (docs/reliability.md, "A moving arm hides small faults").
LAG_FACTOR = 1.5
# Variance ratio (tests' / solve's) below which every row's sigma is within 1 %.
SAME_TEST_SOLVE = 1.02


@kernel
def noise_step(var, diff, last_diff, held, count):
    """
    Take one sample's differences into the running noise variance var (in place).

    held: the first differences `diff` (2 sigma^2), else the second differences against
    last_diff (6 sigma^2). A non-finite square (an absurd reading's overflow) counts as the
    variance itself; past NOISE_WARMUP each is clipped at NOISE_CLIP variances, so a jump
    does not inflate it. The mean is exact over the first NOISE_SAMPLES, then exponential.
    """
    weight = max(1.0 / (count + 1), 1.0 / NOISE_SAMPLES)
    for i in range(len(var)):
        if held:
            d2 = diff[i] * diff[i]
            d2 *= 0.5
        else:
            d2 = diff[i] - last_diff[i]
            d2 *= d2
            d2 *= 1.0 / 6.0
        if not np.isfinite(d2):
            d2 = var[i]
        if count >= NOISE_WARMUP:
            d2 = min(d2, NOISE_CLIP * var[i])
        var[i] += (d2 - var[i]) * weight


class LiveNoise:
    """Running noise variance and per-sample change of each gauge (gauge units)."""

    def __init__(self, noise, guard):
        self.var = noise**2          # the live estimate, updated in place
        self.floor = noise**2        # the calibration's
        self.count = 0               # differences taken in so far
        self._guard = guard
        self._unchanged = STUCK_FRACTION * noise
        self._last = None            # the last readings and their change before
        self._last_diff = None

    def warm(self):
        """Say whether enough differences were seen for the residual test to start."""
        return self.count >= NOISE_WARMUP

    def ratio(self):
        """Return each gauge's live noise over its calibration noise; None before warm."""
        if self.count < NOISE_SAMPLES:
            return None
        return np.sqrt(self.var / self.floor)

    def track(self, z, jumped, held):
        """
        Update the live noise and the change of each gauge with z; -> changed (bool, m).

        The noise is a running mean (see NOISE_SAMPLES) within a segment of the joint
        stream, never across a jump (`jumped`: the pose jumped since the last sample),
        where the gauges step with the load: of squared first differences while the pose
        is held (`held`: the same joint positions as the last sample, so only noise
        changes the gauges; 2 sigma^2), else of squared second differences (6 sigma^2).
        changed is a change beyond STUCK_FRACTION of the noise since the last sample,
        None at the first sample.
        """
        last = self._last
        self._last = z
        if last is None:
            return None
        with self._guard.quiet():
            diff = z - last
            if not jumped and (held or self._last_diff is not None):
                noise_step(self.var, diff, diff if held else self._last_diff, held,
                           self.count)
                self.count += 1
            self._last_diff = None if jumped else diff
            return np.abs(diff) > self._unchanged


@kernel
def test_variances(var, floor, row_per_gauge_squared, dynamic, moving, dynamics_error,
                   previous, dt, lag_gain, envelope, published, model):
    """
    Write the tests' row variances into model; -> whether any is not the published one's.

    The live noise (never below the calibration's) in the rows' units; while `moving`,
    plus (dynamics_error x the inertial part `dynamic`)^2 and, when dt > 0 (the lag
    allowance: the last moving sample's `previous` dt ago), (lag_gain x the envelope of
    the inertial part's rate of change)^2; the envelope (in place) decays with
    LAG_ENVELOPE_TIME, and starts again at zero without a previous sample.
    """
    decay = math.exp(-dt / LAG_ENVELOPE_TIME) if dt > 0.0 else 0.0
    differs = False
    for i in range(len(var)):
        row = max(var[i], floor[i]) * row_per_gauge_squared[i]
        if moving:
            error = dynamic[i] * dynamics_error
            row = error * error + row
            if dt > 0.0:
                rate = abs(dynamic[i] - previous[i])
                rate *= 1.0 / dt
                envelope[i] = max(envelope[i] * decay, rate)
                lag = envelope[i] * lag_gain
                row += lag * lag
            else:
                envelope[i] = 0.0
        model[i] = row
        differs = differs or row > published[i] * SAME_TEST_SOLVE
    return differs


class LiveWeights:
    """The tests' row sigmas: live noise plus, while moving, the inertial loads' error."""

    def __init__(self, estimator, noise, live, settings):
        self.settings = settings
        self._live = live
        # Row units per gauge unit (1 for the compliance model, 1 / gamma for actual_frame).
        self._row_per_gauge_squared = (estimator.sigma / noise)**2
        self._published_var = estimator.sigma**2
        self._dynamic = None        # (t, the last system's dynamic part)
        self._lag_rate = np.zeros(len(noise))

    def restart(self):
        """Forget the last motion: the joint stream jumped to a new segment."""
        self._dynamic = None

    def system(self, t, system, delay):
        """
        -> the system weighted for the tests (residual, jump): the published one may serve.

        The tests weigh each row by the live gauge noise (never below the calibration's)
        and add, while the arm moves, the error of its inertial load in quadrature:
        dynamics_error of that load, and LAG_FACTOR x delay (the joint accelerations' [s])
        x its rate of change (an envelope of it). The tests need their own solve: the
        published one spreads a large row's model error over the others' residuals.
        """
        dynamic, previous = system.dynamic, self._dynamic
        moving = dynamic is not None
        self._dynamic = (t, dynamic) if moving else None
        dt = (t - previous[0] if moving and previous is not None and t > previous[0]
              and delay > 0.0 else 0.0)
        model = np.empty(len(self._lag_rate))
        if not test_variances(self._live.var, self._live.floor, self._row_per_gauge_squared,
                              dynamic if moving else self._lag_rate, moving,
                              self.settings.dynamics_error,
                              previous[1] if dt > 0.0 else self._lag_rate, dt,
                              LAG_FACTOR * delay, self._lag_rate, self._published_var, model):
            # Every row's test sigma within 1 % of the published one: its solve will do.
            return system
        return LinearSystem(system.kin, system.a, system.y, np.sqrt(model), dynamic)
