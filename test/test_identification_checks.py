"""
Identification that says when it cannot (issue 26, item 6).

A run that excites almost nothing is refused with the joints to move (or, forced, written
with a warning); the figures reported come from data that neither fitted nor chose the
model, and say when that data repeats the training run; rows beyond the identification
run's joint ranges are counted alike in a file and a stream.
"""
from dataclasses import replace

from conftest import run_cli
import numpy as np
import pytest
from test_identification import Arm, GRAVITY, phantom, SENSORS, URDF

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.files.samples import read_samples, Samples, write_samples
from torque_calib_ros.core.identification import excitation
from torque_calib_ros.core.identification.excitation_check import check_excitation
from torque_calib_ros.core.identification.held_out import repeats
from torque_calib_ros.core.identification.model_terms import identify_dynamics, Run
from torque_calib_ros.core.sensor_model.dynamics_model import (BodyInertial, DynamicsModel,
                                                               RangeCheck)
from torque_calib_ros.sim import motion
from torque_calib_ros.sim.urdf_errors import perturb_inertials

HOME = np.array([0.0, -1.2, 1.2, -1.0, 1.0, 0.3])
RATE = 100.0      # Hz: what the check and the refusal need of a run, not the gauges' rate
JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
          'wrist_2_joint', 'wrist_3_joint')


@pytest.fixture(scope='module')
def arm():
    return Arm()


def vendor_urdf():
    """Return the user's URDF text of Arm(): inertials 20 % off."""
    return perturb_inertials(URDF.read_text(), np.random.default_rng(5), (0.2, 0.2),
                             (0.02, 0.02), (0.2, 0.2))


def swing(seconds, amplitudes, frequencies):
    """Return q, v, a of joints about HOME: amplitude [rad], frequency [Hz] per joint."""
    t = np.arange(int(seconds * RATE)) / RATE
    w = 2.0 * np.pi * np.asarray(frequencies, dtype=float)
    angle = np.outer(t, w)
    amplitudes = np.asarray(amplitudes, dtype=float)
    return (HOME + amplitudes * np.sin(angle), amplitudes * w * np.cos(angle),
            -amplitudes * w**2 * np.sin(angle))


def played(arm, q, v, a, seed=0):
    """Return the truth arm's readings of a motion: a Run as a recording gives it."""
    rng = np.random.default_rng(seed)
    z = np.array([arm.arm.readings(qq, rng=rng, velocities=vv, accelerations=aa)
                  for qq, vv, aa in zip(q, v, a)])
    return Run(q, v, a, z)


# The weak runs: one wrist joint +-0.05 rad; two joints slowly (0.09 and 0.13 rad/s), the
# others still; every joint swinging in lockstep (same frequency and phase), which covers
# range and speed but leaves the dynamics unseparated (measured: held out on its own
# repeating data 0.024 N, on a planned excitation 0.34 N, 13x the true model).
WEAK = {
    'one wrist joint': ([0, 0, 0, 0, 0, 0.05], [0, 0, 0, 0, 0, 0.3], JOINTS,
                        'move wrist_3_joint more (range 0.1 of 0.2 rad, speed 0.094 of 0.2'),
    'two joints slowly': ([0, 0.3, 0.3, 0, 0, 0], [0, 0.05, 0.07, 0, 0, 0], JOINTS,
                          'move elbow_joint more (speed 0.13 of 0.2 rad/s)'),
    'lockstep': ([0.53] * 6, [0.3] * 6, (), 'the joints move too much alike'),
}


@pytest.mark.parametrize('case', sorted(WEAK))
def test_a_weak_run_is_refused_with_the_joints_to_move(arm, case):
    amplitudes, frequencies, named, said = WEAK[case]
    run = played(arm, *swing(20.0, amplitudes, frequencies))
    with pytest.raises(InputError) as refused:
        identify_dynamics(arm.user_robot, arm.calibration, run)
    text = str(refused.value)
    print(text)
    assert 'the run does not excite the dynamics' in text and said in text
    assert all(f'move {name} more' in text for name in named)
    assert 'identify --force writes it anyway' in text


def test_runs_that_identify_well_pass_the_check(arm):
    """A planned excitation, and the sinusoids the other tests identify from."""
    robot = arm.user_robot
    limits = excitation.excitation_limits(robot)
    plan = excitation.plan_excitation(robot, limits, excitation.FourierBasis(8.0, 5),
                                      budget=1.0)
    runs = {'planned': plan.trajectory.evaluate(np.arange(0.0, 16.0, 1 / 250)),
            'three sines': (lambda r: (r.positions, r.velocities, r.accelerations))(
                arm.run(3.0, seed=4)),
            'one sine, 1 rad/s': motion.sinusoids(arm.robot, np.arange(5000) / 500, 1.0,
                                                  np.random.default_rng(2))}
    for name, (q, v, a) in runs.items():
        check = check_excitation(robot, q, v, a)
        print(name, check.text())
        assert check.ok, check.text()
    assert check_excitation(robot, *runs['planned']).condition == pytest.approx(
        plan.condition, rel=0.5)


def test_a_forced_weak_run_is_written_with_the_warning(arm, tmp_path):
    run = played(arm, *swing(10.0, *WEAK['one wrist joint'][:2]))
    result = identify_dynamics(arm.user_robot, arm.calibration, run, terms=('inertia',),
                               force=True)
    warning = result.dynamics.warnings[0]
    assert warning.startswith('written with --force: excitation: ') and 'wrist_3_joint' in warning
    assert f'warning: {warning}' in result.lines
    write_calibration(tmp_path / 'dyn.yaml', result.calibration)
    back = read_calibration(tmp_path / 'dyn.yaml').dynamics
    assert back.warnings == [warning]
    assert back.data['excitation']['joints']['wrist_3_joint']['range'] == pytest.approx(0.1)


def test_the_command_refuses_a_weak_run_and_writes_it_with_force(arm, tmp_path, capsys):
    q, v, a = swing(20.0, *WEAK['two joints slowly'][:2])
    run = played(arm, q, v, a)
    n = len(q)
    write_samples(tmp_path / 'run.csv', Samples(np.arange(n) / RATE, np.zeros(n),
                                                np.zeros((n, 3)), q, run.readings,
                                                velocities=v, accelerations=a),
                  arm.robot.joint_names, arm.layout.names)
    write_calibration(tmp_path / 'cal.yaml', arm.calibration)
    (tmp_path / 'user.urdf').write_text(vendor_urdf())
    argv = ['identify', '--urdf', tmp_path / 'user.urdf', '--calibration', tmp_path / 'cal.yaml',
            '--samples', tmp_path / 'run.csv', '--out', tmp_path / 'dyn.yaml']
    code, out, err = run_cli(argv, capsys)
    assert code == 2 and err.count('\n') == 1
    assert 'move shoulder_lift_joint more' in err and 'move elbow_joint more' in err
    assert not (tmp_path / 'dyn.yaml').exists()
    code, out, err = run_cli(argv + ['--force', '--terms', 'inertia'], capsys)
    assert code == 0, err
    assert 'warning: written with --force: excitation:' in out
    assert read_calibration(tmp_path / 'dyn.yaml').dynamics.warnings


def test_a_later_period_or_a_replay_is_a_repeat_another_motion_is_not(arm):
    robot = arm.user_robot
    limits = excitation.excitation_limits(robot)
    plans = [excitation.plan_excitation(robot, limits, excitation.FourierBasis(8.0, 5),
                                        seed=seed, budget=0.0) for seed in (1, 2)]
    two_periods = plans[0].trajectory.evaluate(np.arange(0.0, 16.0, 1 / 250))[0]
    cut = int(0.8 * len(two_periods))
    assert repeats(two_periods[:cut], two_periods[cut:])[0]
    # The same trajectory played again, recorded at another rate with a tracking error.
    again = plans[0].trajectory.evaluate(np.arange(0.003, 8.0, 1 / 1000))[0]
    again = again + np.random.default_rng(0).normal(scale=1e-3, size=again.shape)
    assert repeats(two_periods, again)[0]
    other = plans[1].trajectory.evaluate(np.arange(0.0, 8.0, 1 / 250))[0]
    assert not repeats(two_periods, other)[0]
    sines = arm.run(12.0, seed=2).positions
    assert not repeats(sines[:int(0.8 * len(sines))], sines[int(0.8 * len(sines)):])[0]


def _identified_model(arm, ranges):
    """Return a DynamicsModel with one body and the run `ranges` given."""
    model = arm.user_robot.model
    body = BodyInertial(JOINTS[5], 'wrist_3_link', model.inertias[6].toDynamicParameters(),
                        model.inertias[6].toDynamicParameters())
    return DynamicsModel(['inertia'], [body], {}, {'joint_range': ranges}, {})


def test_rows_beyond_the_run_are_counted_alike_in_a_file_and_a_stream(arm):
    names = list(arm.robot.joint_names)
    dynamics = _identified_model(arm, {n: [-0.5, 0.5] for n in names})
    q = np.zeros((50, len(names)))
    q[10:20, 1] = 0.7           # beyond by 0.2: counted
    q[30:35, 4] = -0.55         # within RANGE_MARGIN of the run: not
    q[40:42, [1, 5]] = 2.0
    file_check, stream_check = RangeCheck(dynamics, names), RangeCheck(dynamics, names)
    beyond = file_check.update_many(q)
    assert [stream_check.update(row) for row in q] == list(beyond)
    for check in (file_check, stream_check):
        assert (check.beyond, check.total) == (12, 50)
        assert check.counts() == {names[1]: 12, names[5]: 2}
        assert check.text().startswith('12 of 50 joint states go beyond the joint ranges')
    assert dynamics.beyond_run(q, names) == (12, [names[1], names[5]])
    nothing = RangeCheck(DynamicsModel([], [], {}, {'joint_range': {}}, {}), names)
    assert not nothing.update(q[40]) and nothing.text() is None
    assert RangeCheck(None, names).text() is None


def test_estimate_bag_says_how_many_joint_states_were_beyond(arm):
    from torque_calib_ros.core.estimation.estimation import WrenchEstimator
    from torque_calib_ros.tools.replay import replay_messages, pipeline_of
    names = list(arm.robot.joint_names)
    q = swing(1.0, [0.4] * 6, [0.5] * 6)[0]
    ranges = {n: [float(HOME[k] - 0.1), float(HOME[k] + 0.1)] for k, n in enumerate(names)}
    cal = replace(arm.calibration, dynamics=_identified_model(arm, ranges))
    estimator = WrenchEstimator(arm.user_robot, cal, dynamics='full')
    messages = []
    for k, qq in enumerate(q):
        messages += [('joint_state', k / RATE, k / RATE, list(qq), None),
                     ('gauge', None, k / RATE + 1e-4, list(arm.arm.readings(qq)), None)]
    replay = replay_messages(pipeline_of(estimator, cal, arm.user_robot, 40.0), messages)
    expected = RangeCheck(cal.dynamics, names)
    expected.update_many(q)
    assert expected.beyond > 0
    assert replay.lines()[-1] == expected.text()


def _phase_shifted(path, out, share):
    """Write a periodic trajectory CSV started `share` of the way in (rows rotated)."""
    lines = path.read_text().splitlines()
    head, rows = lines[0], lines[1:-1]           # the last row is the first again
    k = int(share * len(rows))
    stamps = [row.split(',', 1)[0] for row in rows]
    rotated = [f'{t},{row.split(",", 1)[1]}' for t, row in zip(stamps, rows[k:] + rows[:k])]
    out.write_text('\n'.join([head] + rotated) + '\n')


@pytest.mark.slow
def test_a_planned_excitation_validated_on_a_second_run_reports_what_a_third_gives(
        tmp_path, capsys):
    """
    Plan excitations, play them on the simulated arm, identify on the first.

    Without --validate the report set (the run's last block) is the first period again:
    said. Validated on a second run of another planned motion, the reported phantom is
    within 1.2x of what estimate gives on a third run of that motion (another phase, other
    noise); on a run of a third motion the same holds once each run's noise floor (the
    true model's phantom on it) is taken out.
    """
    g = ','.join(repr(float(x)) for x in GRAVITY)
    arm = Arm()
    wrong = tmp_path / 'vendor.urdf'
    wrong.write_text(vendor_urdf())
    write_calibration(tmp_path / 'cal.yaml', arm.calibration)
    terms = ['--offset-nm', '2', '--viscous-nm', '0.3', '--coulomb-nm', '0.5', '--max-force',
             '0', f'--gravity={g}', '--sensors', SENSORS]
    for k in (1, 2, 3):
        code, _, err = run_cli(['plan', '--excitation', '--urdf', wrong, '--period', '8',
                                '--rate', '100', '--budget', '2', '--seed', k, '--out',
                                tmp_path / f'traj{k}.csv'], capsys)
        assert code == 0, err
    _phase_shifted(tmp_path / 'traj2.csv', tmp_path / 'traj2_later.csv', 0.3)
    plays = {'run1': 'traj1', 'run2': 'traj2', 'run2_later': 'traj2_later', 'run3': 'traj3'}
    for seed, (run, traj) in enumerate(plays.items()):
        code, _, err = run_cli(['simulate', '--urdf', URDF, '--kind', 'motion', '--trajectory',
                                tmp_path / f'{traj}.csv', '--seed', 10 + seed, *terms, '--out',
                                tmp_path / f'{run}.csv'], capsys)
        assert code == 0, err
    identify = ['identify', '--urdf', wrong, '--calibration', tmp_path / 'cal.yaml',
                '--samples', tmp_path / 'run1.csv']
    code, out, err = run_cli(identify + ['--out', tmp_path / 'alone.yaml'], capsys)
    assert code == 0, err
    assert 'warning: the report set repeats the data the model was fitted on' in out
    assert not read_calibration(tmp_path / 'alone.yaml').dynamics.report['independent']
    code, out, err = run_cli(identify + ['--validate', tmp_path / 'run2.csv', '--out',
                                         tmp_path / 'dyn.yaml'], capsys)
    assert code == 0, err
    print(out)
    assert 'report set: run2.csv, a second run' in out and 'repeats' not in out
    report = read_calibration(tmp_path / 'dyn.yaml').dynamics.report
    assert report['independent'] and report['data']['file'] == 'run2.csv'
    reported = report['phantom_force_rms'][report['model']]
    assert max(report['torque_rms'][report['model']].values()) < 0.05   # N m
    figures, floors = {}, {}
    for run in ('run2', 'run2_later', 'run3'):
        code, out, err = run_cli(['estimate', '--urdf', wrong, '--calibration',
                                  tmp_path / 'dyn.yaml', '--samples', tmp_path / f'{run}.csv',
                                  '--out', tmp_path / 'w.csv'], capsys)
        assert code == 0, err
        figures[run] = float(out.split('true_* columns: ')[1].split()[0])
        samples = read_samples(tmp_path / f'{run}.csv', arm.robot.joint_names,
                               arm.layout.names, loads=False)
        floors[run] = phantom(arm.robot, arm.true_model(), Run(
            samples.positions, samples.velocities, samples.accelerations, samples.readings))
    print(f'reported (run2) {reported:.4f} N; estimate on {figures}; the true model {floors}')
    assert reported == pytest.approx(figures['run2'], rel=0.01)
    assert figures['run2_later'] / 1.2 <= reported <= 1.2 * figures['run2_later']
    excess, third = reported / floors['run2'], figures['run3'] / floors['run3']
    assert third / 1.2 <= excess <= 1.2 * third
