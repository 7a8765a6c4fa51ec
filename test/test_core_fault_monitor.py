"""Fault monitor against known truth: a simulated arm at 500 Hz, moving and pushed."""
import dataclasses
import math

from fault_inputs import simulated_arm
import numpy as np
import pytest

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.model.joint_motion import JointMotion
from torque_calib_ros.core.monitoring.fault_monitor import FaultMonitor, MonitorSettings
from torque_calib_ros.core.monitoring.residual_test import chi2_threshold
from torque_calib_ros.sim import motion, routine, truth
from torque_calib_ros.sim.faults import GaugeFault

# Minutes of simulated samples: run alone with -m fault_monitor.
pytestmark = pytest.mark.fault_monitor

RATE = 500.0
FAULT_AT = 1.5   # s


@pytest.fixture(scope='module')
def setup():
    return simulated_arm()


def play(setup, seconds, fault=None, settings=None, force_only=False, seed=1):
    """Run the monitor on the moving arm; -> per-sample records and the estimator."""
    robot, arm, cal, steps = setup
    est = WrenchEstimator(robot, cal, force_only=force_only)
    monitor = FaultMonitor(est, cal, settings)
    player = routine.RoutinePlayer(steps, np.zeros(6), 0.0)
    rng = np.random.default_rng(seed)
    records = []
    for k in range(int(seconds * RATE)):
        t = k / RATE
        state = player.state(t)
        z, external = arm.measure(state.positions, wrench_ee=state.wrench, rng=rng)
        if fault is not None:
            z = fault.apply(t, z)
        result = monitor.update(t, z, est.linear_system(state.positions, z))
        error = result.estimate.wrench[:3] - external[:3] if result.publish else None
        records.append((t, result, error))
    return records, est


@pytest.fixture(scope='module')
def clean_run():
    runs = []

    def run(setup):
        if not runs:
            runs.append(play(setup, 4.0)[0])
        return runs[0]
    return run


def named_after(records, name):
    return next(t for t, r, _ in records if name in r.suspects) - FAULT_AT


def chi2_survival_even(dof, x):
    """Exact P(chi2(dof) > x) for even dof: exp(-x/2) sum_{i < dof/2} (x/2)^i / i!."""
    half = x / 2.0
    return sum(math.exp(-half + i * math.log(half) - math.lgamma(i + 1))
               for i in range(dof // 2))


@pytest.mark.parametrize('dof', [2, 10, 100, 400])
def test_chi2_threshold_against_the_exact_law(dof):
    tail = chi2_survival_even(dof, float(chi2_threshold(dof)))
    # Within a factor 3 of the asked 1e-9 for large dof; conservative (smaller) for small.
    assert tail < 3e-9
    if dof >= 100:
        assert tail > 1e-10


def test_no_false_alarm_in_a_clean_minute(setup):
    records, _ = play(setup, 60.0)
    assert all(r.publish and not r.suspects for _, r, _ in records)


@pytest.mark.parametrize('kind', ['stuck', 'bias', 'saturate', 'absurd'])
@pytest.mark.parametrize('sensor', [1, 4, 7])
def test_fault_named_within_a_second_and_excluded(setup, clean_run, kind, sensor):
    _, arm, cal, _ = setup
    size = {'bias': 60.0 * arm.noise[sensor],
            'saturate': cal.sensors[sensor].reading_range[1]}.get(kind, 0.0)
    records, est = play(setup, 4.0, GaugeFault(kind, sensor, FAULT_AT, size))
    name = est.sensor_names[sensor]
    assert named_after(records, name) < 1.0
    assert all(set(r.suspects) <= {name} for _, r, _ in records)
    # The same ticks (same poses, pushes and noise) without the fault.
    clean_records = clean_run(setup)
    ticks = [k for k, (_, r, _) in enumerate(records) if r.publish and name in r.excluded]
    assert len(ticks) > 0.5 * RATE * (4.0 - FAULT_AT)
    excluded = force_rms([records[k][2] for k in ticks])
    assert excluded < 2.0 * force_rms([clean_records[k][2] for k in ticks])


def test_residual_test_names_a_drifting_gauge_with_redundancy(setup):
    # No jump (the per-sample check is off): only the windowed residual test can see it.
    _, arm, _, _ = setup
    settings = MonitorSettings(jump_sigma=1e9)
    records, est = play(setup, 4.0, GaugeFault('bias', 3, FAULT_AT, 60.0 * arm.noise[3]),
                        settings, force_only=True)
    assert named_after(records, 's4') < 0.1
    assert 'disagrees with the other sensors' in records[-1][1].suspects['s4']
    assert all(set(r.suspects) <= {'s4'} for _, r, _ in records)


def test_one_redundant_row_detects_without_naming(setup):
    # Without s6: 7 usable sensors for 6 unknowns, one redundant row.
    robot, arm, cal, steps = setup
    seven = dataclasses.replace(cal, sensors=list(cal.sensors))
    seven.sensors[5] = dataclasses.replace(cal.sensors[5], identifiable=False)
    settings = MonitorSettings(jump_sigma=1e9)
    records, _ = play((robot, arm, seven, steps), 2.5,
                      GaugeFault('bias', 3, FAULT_AT, 60.0 * arm.noise[3]), settings)
    after = [r for t, r, _ in records if t >= FAULT_AT + 0.1]
    assert all(not r.publish and not r.suspects for r in after)
    assert 'the sensors disagree' in after[-1].message


def test_transient_fault_is_readmitted_after_the_hold_time(setup):
    _, arm, _, _ = setup

    class Transient(GaugeFault):

        def apply(self, t, readings):
            return super().apply(t, readings) if t < FAULT_AT + 0.2 else np.array(readings)

    settings = MonitorSettings(hold_time=0.5)
    records, _ = play(setup, 3.5, Transient('bias', 1, FAULT_AT, 60.0 * arm.noise[1]),
                      settings)
    excluded = [t for t, r, _ in records if 's2' in r.excluded]
    assert excluded[0] == pytest.approx(FAULT_AT)
    # Agreeing again from FAULT_AT + 0.2: back after the hold time, within a window.
    assert FAULT_AT + 0.7 <= excluded[-1] < FAULT_AT + 0.9
    assert not records[-1][1].suspects


def test_exclusion_that_leaves_too_few_sensors_publishes_nothing(setup):
    # Three of eight gauges absurd: five left for six unknowns.
    faults = [GaugeFault('absurd', k, FAULT_AT) for k in range(3)]

    class Several(GaugeFault):

        def apply(self, t, readings):
            for fault in faults:
                readings = fault.apply(t, readings)
            return readings

    records, _ = play(setup, 2.0, Several('absurd', 0, FAULT_AT))
    after = [r for t, r, _ in records if t >= FAULT_AT]
    assert all(not r.publish for r in after)
    assert set(after[0].suspects) == {'s1', 's2', 's3'}
    assert 'too few trustworthy sensors' in after[0].message


def test_without_exclusion_the_suspect_is_named_and_still_used(setup):
    records, _ = play(setup, 2.0, GaugeFault('stuck', 1, FAULT_AT),
                      MonitorSettings(exclude_faulty=False))
    last = records[-1][1]
    assert 's2' in last.suspects and not last.excluded and last.publish
    assert 'exclude_faulty is false' in last.message


@pytest.mark.parametrize('field,value', [('window', 1), ('hold_time', -1.0),
                                         ('jump_sigma', float('nan'))])
def test_bad_settings_are_refused_with_the_name(setup, field, value):
    robot, _, cal, _ = setup
    with pytest.raises(InputError, match=field):
        FaultMonitor(WrenchEstimator(robot, cal), cal, MonitorSettings(**{field: value}))


def test_the_paper_model_that_misfits_has_no_residual_test(setup):
    # Table 1's sensor 6 has a large axial sensitivity the 5-parameter model cannot hold.
    robot, arm, cal, steps = setup
    monitor = FaultMonitor(WrenchEstimator(robot, cal, model='actual_frame'), cal)
    assert 'does not fit' in monitor.residual_test_off and 's6' in monitor.residual_test_off
    assert FaultMonitor(WrenchEstimator(robot, cal), cal).residual_test_off is None


@pytest.fixture(scope='module')
def moving(setup):
    """Give the demo's validation moves and sways (played with the node's causal filter)."""
    robot, arm, cal, _ = setup
    steps = routine.validation_steps(robot, np.random.default_rng(2), 2, 5.0, 0.6, 2.0, 1,
                                     (1.0,))
    return steps, sum(getattr(s, 'duration', 0.0) for s in steps)


def play_moving(setup, steps, seconds, fault=None, dynamics_error=None, motion_delay=None):
    """Run the monitor on full dynamics, v and a as the node has them: -> (suspects, est)."""
    robot, arm, cal, _ = setup
    est = WrenchEstimator(robot, cal, dynamics='full')
    motion = JointMotion()
    settings = MonitorSettings()
    delay = motion.delay if motion_delay is None else motion_delay
    if dynamics_error is not None:
        settings.dynamics_error = dynamics_error
    monitor = FaultMonitor(est, cal, settings)
    player = routine.RoutinePlayer(steps, np.zeros(6), 0.0)
    rng = np.random.default_rng(3)
    suspects = []
    for k in range(int(seconds * RATE)):
        t = k / RATE
        state = player.state(t)
        z = arm.readings(state.positions, wrench_ee=state.wrench, rng=rng,
                         velocities=state.velocities, accelerations=state.accelerations)
        if fault is not None:
            z = fault.apply(t, z)
        v, a = motion.update(t, state.positions, state.velocities)
        system = est.linear_system(state.positions, z, velocities=v, accelerations=a)
        result = monitor.update(t, z, system, motion_delay=delay)
        suspects.append((t, set(result.suspects), result.publish))
    return suspects, est


# Four industrial moves whose first samples, uncapped, excluded a healthy sensor for 1 s.
MOVES, SEED = 4, 0


def play_trapezoids(setup, moves, seed, fault=None, hold=0.5):
    """
    Pose to pose as an industrial controller moves: -> [(suspects, published)] per sample.

    Trapezoidal speed profiles at UR's defaults (1.4 rad/s^2, 1 rad/s), a hold before
    each, pushed, v and a as the node has them (the causal filter on measured velocities).
    """
    robot, arm, cal, _ = setup
    rng = np.random.default_rng(seed)
    poses = truth.random_positions(robot, moves + 1, rng, span=1.5)
    segments = [motion.trapezoid(a, b, 1.4, 1.0) for a, b in zip(poses, poses[1:])]
    starts = hold + np.cumsum([0.0] + [duration + hold for duration, _ in segments])
    # Each move starts just before a sample: its gauges feel the new acceleration, its
    # velocity has hardly changed (the worst case of a step between two samples).
    starts = np.ceil(starts * RATE) / RATE - 0.05 / RATE
    stamps = np.arange(int(starts[-1] * RATE)) / RATE
    wrenches = motion.pushes(stamps, rng)
    est = WrenchEstimator(robot, cal, dynamics='full')
    joint_motion = JointMotion()
    monitor = FaultMonitor(est, cal, MonitorSettings())
    records = []
    for t, wrench in zip(stamps, wrenches):
        k = min(max(int(np.searchsorted(starts, t, side='right')) - 1, 0), moves - 1)
        q, qd, qdd = segments[k][1](t - starts[k])
        z = arm.readings(q, wrench_ee=wrench, rng=rng, velocities=qd, accelerations=qdd)
        if fault is not None:
            z = fault.apply(t, z)
        v, a = joint_motion.update(t, q, qd)
        result = monitor.update(t, z, est.linear_system(q, z, velocities=v, accelerations=a),
                                motion_delay=joint_motion.delay)
        records.append((t, set(result.suspects), result.publish))
    return records


def test_acceleration_steps_are_not_taken_for_a_fault(setup, monkeypatch):
    # A trapezoidal profile steps every joint's acceleration; the causal filter follows a
    # step within a few ms (the lag allowance then holds it), not at its first sample.
    records = play_trapezoids(setup, MOVES, SEED)
    assert all(published and not names for _, names, published in records)
    # Without the cap on one sample's statistics, those first samples raise alarms.
    monkeypatch.setattr(FaultMonitor, '_capped', lambda self, dof, *stats: stats)
    records = play_trapezoids(setup, MOVES, SEED)
    assert sum(1 for _, names, _ in records if names) > 0.01 * len(records)


def test_a_fault_is_named_through_acceleration_steps(setup):
    # The cap keeps a single sample from convicting; a bias that stays is still named.
    _, arm, cal, _ = setup
    start, sensor = 2.0, 7   # in the second move
    name = cal.sensors[sensor].spec.name
    records = play_trapezoids(setup, MOVES, SEED,
                              GaugeFault('bias', sensor, start, 60.0 * arm.noise[sensor]))
    named = next(t for t, names, _ in records if name in names) - start
    assert 0.0 <= named < 1.0
    assert all(names <= {name} for _, names, _ in records)


def test_a_moving_arm_is_not_taken_for_a_fault(setup, moving):
    # Moves within the URDF's speed limits and sways at 1 rad/s: inertial loads up to a
    # thousand gauge sigmas, accelerations from the causal filter 8 ms late.
    steps, seconds = moving
    suspects, _ = play_moving(setup, steps, seconds)
    assert all(publish and not names for _, names, publish in suspects)
    # Without the allowance for the dynamic model's error, the same run raises alarms: the
    # check above is not empty.
    suspects, _ = play_moving(setup, steps, seconds, dynamics_error=0.0, motion_delay=0.0)
    assert sum(1 for _, names, _ in suspects if names) > 0.05 * len(suspects)


# s1 carries the largest inertial loads: while it sways, a bias must stand out of
# dynamics_error times them (60 sigma does not there; it does on s7 and s4).
@pytest.mark.parametrize('kind,sensor,size', [('bias', 7, 60.0), ('bias', 1, 150.0),
                                              ('stuck', 1, 0.0)])
def test_a_fault_is_named_while_the_arm_moves(setup, moving, kind, sensor, size):
    steps, seconds = moving
    _, arm, _, _ = setup
    start = seconds - 4.0   # in the last sway, pushed
    suspects, est = play_moving(setup, steps, seconds,
                                GaugeFault(kind, sensor, start, size * arm.noise[sensor]))
    name = est.sensor_names[sensor]
    named = next(t for t, names, _ in suspects if name in names) - start
    assert 0.0 <= named < 1.0
    assert all(names <= {name} for _, names, _ in suspects)
