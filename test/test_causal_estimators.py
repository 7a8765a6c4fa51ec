"""
The causal estimators of a moving arm and the delays the package states for them.

On the simulated arm (Table 1 sensors, the oracle calibration): each estimator's step test
(core/session/step_test.py) gives its filters' delays and reads the step in steady state; a
push through the true sensors' rows (crosstalk and all) shows the same delays; on a still
stream every estimator gives the same wrench; in a fast move the consistent filter reaches
the zero-phase floor where inverse dynamics does not; the deadband; bad settings said.
"""
from dataclasses import replace
import math

from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest
from torque_calib_ros.core.contact.features import check_deadband, deadband
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.estimation.momentum import (check_estimator, CONSISTENT,
                                                       ESTIMATORS, INVERSE_DYNAMICS,
                                                       OBSERVER)
from torque_calib_ros.core.estimation.stream import PUBLISHED
from torque_calib_ros.core.model.joint_motion import joint_motion, lowpass_rows
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.session.changes import record_of, record_pairs
from torque_calib_ros.core.session.rehearsal import dummy_pose
from torque_calib_ros.core.session.settings import Settings
from torque_calib_ros.core.session.step_test import filter_step_test, STEP_FORCE, step_test
from torque_calib_ros.sim import motion
from torque_calib_ros.sim.truth import table1_sensors, TruthArm
from torque_calib_ros.tools.replay import pipeline_of

BANDWIDTH = 20.0    # Hz, the momentum forms'
CUTOFF = 10.0       # Hz, ee_wrench_filtered's


@pytest.fixture(scope='module')
def arm():
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    truth = TruthArm(robot, load_layout(SENSORS), table1_sensors(0.01, np.random.default_rng(3)))
    cal = truth.oracle_calibration()
    return robot, truth, cal, WrenchEstimator(robot, cal)


def settings_of(kind, bandwidth=BANDWIDTH, cutoff=CUTOFF, widths=(0.0,) * 6):
    s = Settings()
    return replace(s, stream=replace(s.stream, estimator=kind, estimator_bandwidth=bandwidth),
                   contact=replace(s.contact, filter_cutoff=cutoff, filter_deadband=widths))


def pipeline(arm, kind, differentiation=40.0, **settings):
    robot, _, cal, estimator = arm
    return pipeline_of(estimator, cal, robot, differentiation, True, settings_of(kind, **settings))


def feed(pipe, t, q, v, z):
    """Feed rows (a joint state and its gauge sample each): -> (wrenches, filtered) (N, 6)."""
    wrenches, filtered = [], []
    for k in range(len(t)):
        pipe.joint_state(t[k], t[k], q[k], None if v is None else v[k])
        out = pipe.gauge(z[k], t[k], t[k])
        assert out.kind == PUBLISHED, out.error
        wrenches.append(out.estimate.wrench.copy())
        filtered.append(out.filtered.copy())
    return np.array(wrenches), np.array(filtered)


def crossing(t, r, level, t0):
    """When r first reaches level, linear between samples, never before t0."""
    k = int(np.argmax(r >= level))
    return max(t0, t[k - 1] + (level - r[k - 1]) / (r[k] - r[k - 1]) * (t[k] - t[k - 1]))


# Continuous-time 50 % delay and 10-90 % rise, in time constants: first order (ln 2, ln 9);
# critically damped second order (1 - e^-x (1 + x) = 0.5, and its 10-90 % span).
FIRST = (math.log(2.0), math.log(9.0))
SECOND = (1.678347, 3.357908)


@pytest.mark.parametrize('kind', ESTIMATORS)
def test_the_step_test_gives_each_filter_its_delay_and_reads_the_step(arm, kind):
    dt = 1e-3
    responses = pipeline(arm, kind).step_response(dt)[1]
    raw, filtered = responses['ee_wrench'], responses['ee_wrench_filtered']
    w = 2.0 * math.pi * BANDWIDTH
    # The momentum forms take their inputs as ramps between samples (the step half a
    # sample early); the output low-pass holds each sample over the interval before it.
    expected = {INVERSE_DYNAMICS: (0.0, 0.0), OBSERVER: (FIRST[0] / w - dt / 2, FIRST[1] / w),
                CONSISTENT: (SECOND[0] / w - dt / 2, SECOND[1] / w)}[kind]
    assert raw.delay == pytest.approx(expected[0], abs=2e-4)
    assert raw.rise == pytest.approx(expected[1], abs=3e-4)
    for r in responses.values():
        assert r.gain == pytest.approx(1.0, abs=0.01)   # 10 N +- 1 % in steady state
    if kind == INVERSE_DYNAMICS:
        k = 2.0 * math.pi * CUTOFF
        assert filtered.delay == pytest.approx(FIRST[0] / k - dt, abs=3e-4)
    assert filtered.delay > raw.delay + 0.005


@pytest.mark.parametrize('widths', [(0.0,) * 6, (0.5, 2.0, 0.1, 0.0, 0.05, 0.0)])
@pytest.mark.parametrize('kind', ESTIMATORS)
def test_the_fast_step_test_is_the_whole_pipelines(arm, kind, widths):
    for dt in (1e-3, 5e-3):
        pipe = pipeline(arm, kind, widths=widths)
        fast, reference = filter_step_test(pipe, dt), step_test(pipe, dt)
        for name, r in reference.items():
            assert fast[name].delay == pytest.approx(r.delay, abs=1e-9)
            assert fast[name].rise == pytest.approx(r.rise, abs=1e-9)
            assert fast[name].gain == pytest.approx(r.gain, abs=1e-9)


@pytest.mark.parametrize('kind', ESTIMATORS)
def test_a_push_through_the_true_sensors_shows_the_stated_delay(arm, kind):
    robot, truth, _, _ = arm
    rate = 500.0
    pipe = pipeline(arm, kind)
    t = np.arange(400) / rate
    q = np.tile(dummy_pose(arm[3]), (len(t), 1))
    pushed = t >= 0.1
    push = np.array([3.0, -9.0, 4.0, 0.0, 0.0, 0.0])
    push *= STEP_FORCE / np.linalg.norm(push[:3])
    z = np.array([truth.readings(q[k], wrench_ee=push if pushed[k] else None)
                  for k in range(len(t))])
    wrenches, filtered = feed(pipe, t, q, np.zeros_like(q), z)
    stated = pipe.step_response(1.0 / rate)[1]
    t0 = t[pushed][0]
    for name, out in (('ee_wrench', wrenches), ('ee_wrench_filtered', filtered)):
        r = out[:, :3] @ push[:3] / STEP_FORCE**2
        assert r[-1] == pytest.approx(1.0, abs=0.01)
        assert crossing(t, r, 0.5, t0) - t0 == pytest.approx(stated[name].delay, abs=1e-3)


def test_the_estimators_agree_on_a_still_stream(arm):
    robot, truth, _, estimator = arm
    rng = np.random.default_rng(5)
    t = np.arange(300) / 500.0
    q = np.tile(dummy_pose(estimator), (len(t), 1))
    push = np.array([2.0, -4.0, 6.0, 0.1, -0.2, 0.3])
    z = np.tile(truth.readings(q[0], wrench_ee=push), (len(t), 1))
    results = {kind: feed(pipeline(arm, kind), t, q, np.zeros_like(q), z) for kind in ESTIMATORS}
    reference = results[INVERSE_DYNAMICS]
    np.testing.assert_allclose(reference[0], np.tile(push, (len(t), 1)), atol=1e-6)
    for kind in (CONSISTENT, OBSERVER):
        for mine, theirs in zip(results[kind], reference):
            np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-9)
    # Noise filtered differently, but about the same wrench: the still path is the same.
    z_noisy = z + rng.normal(0.0, truth.noise, z.shape)
    means = {kind: feed(pipeline(arm, kind), t, q, np.zeros_like(q), z_noisy)[0][100:].mean(0)
             for kind in ESTIMATORS}
    for kind in (CONSISTENT, OBSERVER):
        np.testing.assert_allclose(means[kind][:3], means[INVERSE_DYNAMICS][:3], atol=0.05)


def fast_move(arm, seconds=3.0, rate=1000.0):
    """Return a fast move without contact: stamps, positions, velocities, gauges, accelerations."""
    robot, truth, _, _ = arm
    rng = np.random.default_rng(8)
    t = np.arange(int(seconds * rate)) / rate
    q, v, a = motion.sinusoids(robot, t, 1.5, rng, frequency=1.0)
    z = np.array([truth.readings(q[k], velocities=v[k], accelerations=a[k], rng=rng)
                  for k in range(len(t))])
    return t, q, v, z, a


def test_consistent_filtering_of_a_fast_move_reaches_the_zero_phase_floor(arm):
    robot, truth, _, estimator = arm
    t, q, v, z, a = fast_move(arm)
    w = 2.0 * math.pi * BANDWIDTH
    dt = np.diff(t, prepend=t[0])
    restart = np.zeros(len(t), dtype=bool)
    restart[0] = True

    def low_pass(x):
        out = np.empty_like(x)
        lowpass_rows(w, np.ascontiguousarray(x), dt, restart, out)
        return out
    # The floor: the offline estimate (zero-phase accelerations) through the same filter,
    # every term alike and nothing lagging but the filter.
    _, a_zero = joint_motion(t, q, v, zero_phase=True)
    offline = estimator.estimate_many(q, z, velocities=v, accelerations=a_zero)
    settle = t > 0.3   # the filters' start
    floor = force_rms(low_pass(offline.wrench)[settle, :3])
    # Below it, the oracle: the true accelerations, the same filter (the gauges' noise).
    exact = estimator.estimate_many(q, z, velocities=v, accelerations=a)
    oracle = force_rms(low_pass(exact.wrench)[settle, :3])
    consistent = force_rms(feed(pipeline(arm, CONSISTENT), t, q, v, z)[0][settle, :3])
    # Inverse dynamics at 40 Hz, its output through the same filter: the noise filtered
    # alike, the accelerations' lag left.
    lagging = force_rms(low_pass(feed(pipeline(arm, INVERSE_DYNAMICS), t, q, v, z)[0])[settle, :3])
    assert consistent <= 1.2 * floor
    assert consistent <= 1.02 * oracle   # 0.1 % over it on this move
    assert lagging > 1.5 * floor


def test_with_positions_only_the_momentum_forms_lag_one_stage_not_two(arm):
    t, q, _, z, _ = fast_move(arm)
    settle = t > 0.3
    # Without driver velocities both take the velocity stage's (8 ms at 40 Hz); inverse
    # dynamics differentiates it again (16 ms): about twice the error (1.99 N against 1.03 N
    # on this move, 0.0066 N with the true velocities).
    phantom = {kind: force_rms(feed(pipeline(arm, kind), t, q, None, z)[0][settle, :3])
               for kind in ESTIMATORS}
    for kind in (CONSISTENT, OBSERVER):
        assert phantom[kind] < 0.6 * phantom[INVERSE_DYNAMICS]


def test_the_deadband_takes_its_width_off_each_component(arm):
    robot, truth, _, _ = arm
    t, q, v, z, _ = fast_move(arm, seconds=0.5)
    widths = (0.5, 1.0, 0.2, 0.05, 0.02, 0.1)
    plain = feed(pipeline(arm, INVERSE_DYNAMICS), t, q, v, z)
    banded = feed(pipeline(arm, INVERSE_DYNAMICS, widths=widths), t, q, v, z)
    np.testing.assert_array_equal(banded[0], plain[0])   # ee_wrench untouched
    expected = np.sign(plain[1]) * np.maximum(np.abs(plain[1]) - np.array(widths), 0.0)
    np.testing.assert_allclose(banded[1], expected, rtol=0, atol=1e-12)
    assert np.any(banded[1] == 0.0) and np.any(banded[1] != 0.0)
    # The step test reads the step less the band along it.
    gain = pipeline(arm, INVERSE_DYNAMICS, widths=(1.0,) * 3 + (0.0,) * 3).step_response(
        1e-3)[1]['ee_wrench_filtered'].gain
    assert gain < 0.95
    np.testing.assert_array_equal(deadband(np.array([1.0, -2.0]), (0.0, 0.0)), [1.0, -2.0])


def test_an_estimator_and_its_deadband_are_recorded_for_a_replay(arm):
    pipe = pipeline(arm, OBSERVER, bandwidth=12.5, widths=(1.0, 2.0, 3.0, 0.1, 0.2, 0.3))
    back = record_of(record_pairs(pipe.record('start'))).state.settings
    assert back == pipe.settings
    assert back.stream.estimator == OBSERVER and back.stream.estimator_bandwidth == 12.5


@pytest.mark.parametrize('call, message', [
    (lambda: check_estimator('kalman', 20.0), 'estimator must be one of inverse_dynamics, '
     'consistent, observer'),
    (lambda: check_estimator(CONSISTENT, -1.0), 'estimator_bandwidth must be a positive'),
    (lambda: check_deadband([1.0, 2.0]), 'filter_deadband must be six non-negative numbers'),
    (lambda: check_deadband([1.0, -2.0, 0, 0, 0, 0]), 'filter_deadband must be six'),
])
def test_bad_estimator_settings_are_one_line(call, message):
    with pytest.raises(InputError, match=message):
        call()
