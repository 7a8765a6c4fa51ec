"""
What each published output costs in time: its response to a contact step, measured.

The reference (step_test): a throwaway copy of a pipeline (the same estimator, settings and
code) is fed a still arm whose gauges read no contact, then a STEP_FORCE N force on the
tool, put into the readings through the sensors' rows (J^T for joint torque sensors), at
the sample interval of the stream the figures are for. Each output's response along the
force gives its 50 % delay, its 10-90 % rise time and its steady-state gain.

What the node and `estimate` run (filter_step_test): at a still pose every row sees the
same filter and the solve is linear, so the published wrench is the step's own wrench
times the estimator filter's response to a unit step; the same filter classes
(MomentumFilter, LowPass, the deadband) fed that step give the same figures in a
hundredth of the time, so the node can measure again at its stream's rate without holding
up its samples (test/test_causal_estimators.py checks it against the reference). The
trade-off they buy is in docs/dynamics.md.
"""
from collections import deque
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.contact.features import deadband
from torque_calib_ros.core.contact.lowpass import LowPass
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.momentum import INVERSE_DYNAMICS, MomentumFilter
from torque_calib_ros.core.estimation.stream import PUBLISHED
from torque_calib_ros.core.model.joint_motion import derivative_delay
from torque_calib_ros.core.session.rehearsal import dummy_pose, readings_of

STEP_FORCE = 10.0   # N
# The samples before the step: every filter at rest and the fault monitor's noise warm.
SETTLE_SAMPLES = 120
# The step is held this many times the outputs' summed time constants: the slowest output
# is within 1e-3 of its final value there, so the steady state is read, not guessed.
HOLD_TIME_CONSTANTS = 10.0
MAX_SAMPLES = 20000
OUTPUTS = ('ee_wrench', 'ee_wrench_filtered')
# The sample intervals the stream's own rate is the median of.
INTERVALS_KEPT = 256
# s: the interval a step test assumes before the stream has one (a 1 kHz stream).
ASSUMED_INTERVAL = 1e-3
# The step test is measured again when the stream's interval moves by more than this share.
STEP_RETEST = 0.1


@dataclass
class StepResponse:
    """One output's response to the contact step."""

    delay: float     # s, from the step's first sample to 50 % of the steady state
    rise: float      # s, from 10 % to 90 % of it (interpolated, never before the step)
    gain: float      # the steady state over the step

    def text(self):
        return (f'50 % delay {self.delay * 1e3:.1f} ms, 10-90 % rise {self.rise * 1e3:.1f} ms, '
                f'steady state {self.gain * STEP_FORCE:.3f} N of {STEP_FORCE:g} N')


class StepMeter:
    """A pipeline's step test, measured again when its settings or its stream's rate change."""

    def __init__(self):
        self._intervals = deque(maxlen=INTERVALS_KEPT)   # between the last samples
        self._tested = None   # (interval, settings, {output: StepResponse})

    def sample(self, t, last):
        """Count one sample computed at time t [s], the one before it at `last` (or None)."""
        if last is not None and t > last:
            self._intervals.append(t - last)

    def interval(self):
        """Return the median interval of the last samples [s], None before two."""
        return float(np.median(self._intervals)) if self._intervals else None

    def response(self, pipeline, interval=None):
        """
        Each output's step response at `interval` [s]: -> (interval, {output: StepResponse}).

        interval None: the stream's own, ASSUMED_INTERVAL before it has one. The test runs
        again only when the settings change or the interval moves by more than STEP_RETEST.
        """
        if interval is None:
            interval = self.interval() or ASSUMED_INTERVAL
        last = self._tested
        if (last is None or last[1] != pipeline.settings
                or abs(interval - last[0]) > STEP_RETEST * last[0]):
            self._tested = (interval, pipeline.settings,
                            filter_step_test(pipeline, interval))
        return self._tested[0], self._tested[2]


def time_constants(settings):
    """Return the outputs' summed time constants [s]: how long the step must be held."""
    s = settings.stream
    # The momentum forms' stage: the joint-motion filter's shape, its low-frequency delay.
    tau = 0.0 if s.estimator == INVERSE_DYNAMICS else derivative_delay(s.estimator_bandwidth)
    return tau + 1.0 / (2.0 * np.pi * settings.contact.filter_cutoff)


def hold_samples(settings, dt):
    """Return how many samples the step is held for at interval dt [s] (checked)."""
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f'a step test needs a positive sample interval, got {dt}')
    return int(min(MAX_SAMPLES, max(50, np.ceil(HOLD_TIME_CONSTANTS * time_constants(settings)
                                                / dt))))


def filter_step_test(pipeline, dt):
    """
    step_test's figures from the pipeline's filters alone: -> {output: StepResponse}.

    The step's wrench as the estimator publishes it, times each filter's unit-step response
    (the module: the fast form, the same numbers to rounding).
    """
    settings, estimator = pipeline.settings, pipeline.estimator
    hold = hold_samples(settings, dt)
    s = settings.stream
    pose = dummy_pose(estimator)
    step = step_readings(estimator, pose)[1]
    wrench = estimator.solve(estimator.linear_system(pose, step)).wrench
    momentum = (None if s.estimator == INVERSE_DYNAMICS
                else MomentumFilter(s.estimator, s.estimator_bandwidth))
    low_pass = LowPass(settings.contact.filter_cutoff, float('inf'))
    widths = settings.contact.filter_deadband
    unit, nothing = np.ones(1), np.zeros(1)
    times, forces = [], {name: [] for name in OUTPUTS}
    for k in range(SETTLE_SAMPLES + hold):
        t = k * dt
        u = nothing if k < SETTLE_SAMPLES else unit
        r = u[0] if momentum is None else momentum.step(t, u, nothing)[0]
        published = wrench * r
        times.append(t)
        forces['ee_wrench'].append(published[:3])
        forces['ee_wrench_filtered'].append(deadband(low_pass.update(t, published),
                                                     widths)[:3])
    return _responses(times, forces, SETTLE_SAMPLES * dt)


def step_test(pipeline, dt):
    """
    Measure each output's step response at sample interval dt [s]: -> {output: StepResponse}.

    pipeline: the core.session.pipeline.Pipeline whose estimator and settings are measured;
    nothing of it changes (its copy has its own filters and monitor). The reference of
    filter_step_test.
    """
    from torque_calib_ros.core.session.pipeline import Pipeline   # it calls this module
    hold = hold_samples(pipeline.settings, dt)
    copy = Pipeline(pipeline.estimator, pipeline.calibration, pipeline.rule, pipeline.settings)
    estimator = copy.estimator
    pose = dummy_pose(estimator)
    quiet, step = step_readings(estimator, pose)
    still = np.zeros(len(pose))
    times, forces = [], {name: [] for name in OUTPUTS}
    for k in range(SETTLE_SAMPLES + hold):
        t = k * dt
        copy.joint_state(t, t, pose, still)
        out = copy.gauge(quiet if k < SETTLE_SAMPLES else step, t, t)
        if out.kind != PUBLISHED:
            raise InputError(f'the step test was not published ({out.kind}: '
                             f'{out.error.detail if out.error else ""}): no step response')
        times.append(t)
        forces['ee_wrench'].append(out.estimate.wrench[:3].copy())
        forces['ee_wrench_filtered'].append(out.filtered[:3].copy())
    return _responses(times, forces, SETTLE_SAMPLES * dt)


def _responses(times, forces, t0):
    """Each output's StepResponse along the force as published (the outputs' own axes)."""
    final = forces['ee_wrench'][-1]
    along = final / np.linalg.norm(final)
    return {name: _response(np.array(times), np.array(values) @ along / STEP_FORCE, t0)
            for name, values in forces.items()}


def step_readings(estimator, pose):
    """-> (readings of no contact, of STEP_FORCE N along base x on the tool)."""
    force = np.zeros(estimator.unknowns)
    force[0] = STEP_FORCE
    return readings_of(estimator, pose), readings_of(estimator, pose, force)


def _response(t, r, t0):
    """
    Return the StepResponse of response r (fractions of the step) at times t, step at t0.

    The levels are of the steady state (what the output settles at, less a deadband): the
    gain says how far that is from the step.
    """
    final = float(r[-1])

    def crossing(share):
        level = share * final
        k = int(np.argmax(r >= level)) if np.any(r >= level) else None
        if k is None:
            return float('nan')
        if t[k] <= t0 or k == 0:
            return float(t[k])
        # Linear between the samples around it, but not before the step's first sample.
        f = (level - r[k - 1]) / (r[k] - r[k - 1])
        return max(t0, float(t[k - 1] + f * (t[k] - t[k - 1])))
    return StepResponse(crossing(0.5) - t0, crossing(0.9) - crossing(0.1), final)
