"""estimate on a moving arm: the joint motion from columns, from positions, or none."""
from conftest import ARM_URDF, run_cli as run, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest

from torque_calib_ros.core.contact.payload import Payload
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.files.calibration_file import read_calibration
from torque_calib_ros.core.files.samples import read_samples
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.tools.cli import main

GRAVITY = ','.join(f'{g:.6f}' for g in TILTED_GRAVITY)
COMMON = ['--urdf', ARM_URDF, '--sensors', SENSORS, '--gravity', GRAVITY]
RMS = 'force RMS (per axis) error against the true_* columns: '


@pytest.fixture(scope='module')
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp('motion')
    for argv in (['--kind', 'calibration', '--poses', 100, '--out', d / 'cal.csv'],
                 ['--kind', 'motion', '--poses', 3000, '--peak-speed', 1, '--seed', 3,
                  '--out', d / 'moving.csv'],
                 ['--kind', 'motion', '--poses', 3000, '--peak-speed', 1, '--seed', 3,
                  '--no-motion-columns', '--out', d / 'positions.csv'],
                 ['--kind', 'validation', '--poses', 200, '--seed', 2, '--out', d / 'still.csv']):
        assert main([str(a) for a in ['simulate', *COMMON, *argv]]) == 0
    assert main([str(a) for a in ['fit', *COMMON, '--samples', d / 'cal.csv',
                                  '--out', d / 'cal.yaml']]) == 0
    return d


def estimate(d, capsys, samples, *more):
    code, out, err = run(['estimate', '--urdf', ARM_URDF, '--calibration', d / 'cal.yaml',
                          '--samples', d / samples, '--out', d / 'w.csv', *more], capsys)
    assert code == 0, err
    return out.split('\n')[1], float(out.split(RMS)[1].split()[0])


def test_moving_file_has_stamps_motion_columns_and_truth(data):
    table = np.genfromtxt(data / 'moving.csv', delimiter=',', names=True)
    assert np.allclose(np.diff(table['stamp']), 0.001)
    speed = np.abs(np.column_stack([table[n] for n in table.dtype.names if n.startswith('v')]))
    assert 0.95 < speed.max() <= 1.0
    force = np.linalg.norm(np.column_stack([table[f'true_f{c}'] for c in 'xyz']), axis=1)
    assert 0.5 < force.max() <= 5.0 + 1e-9
    plain = np.genfromtxt(data / 'positions.csv', delimiter=',', names=True)
    assert not any(n.startswith(('v', 'a')) for n in plain.dtype.names if n != 'a')
    np.testing.assert_array_equal(plain['stamp'], table['stamp'])


def settled_force_rms(d, samples, after=0.5):
    """Force RMS (per axis) of w.csv against the truth from `after` s on: past the filters."""
    w = np.genfromtxt(d / 'w.csv', delimiter=',', names=True)
    truth = np.genfromtxt(d / samples, delimiter=',', names=True)
    late = truth['stamp'] >= after
    return force_rms(np.column_stack([w[f'f{c}'] - truth[f'true_f{c}'] for c in 'xyz'])[late])


def test_full_dynamics_from_columns_or_positions_beats_static(data, capsys):
    line, columns = estimate(data, capsys, 'moving.csv')
    assert line == 'dynamics: full, joint motion from the v: and a: columns'
    line, zero_phase = estimate(data, capsys, 'positions.csv')
    assert line.startswith('dynamics: full, joint motion differentiated from the positions')
    assert '20 Hz, 2 filter stages forward and backward, no delay' in line
    line, _ = estimate(data, capsys, 'positions.csv', '--causal')
    causal = settled_force_rms(data, 'positions.csv')
    assert '40 Hz, 2 causal filter stages as the node, acceleration delay 16 ms' in line
    line, static = estimate(data, capsys, 'moving.csv', '--dynamics', 'static')
    assert line.startswith('dynamics: static')
    # At 1 rad/s: the columns as good as a still arm; positions looked at both ways about
    # as good; the node's causal filters pay their 16 ms; static reads the motion as contact.
    assert columns < 0.1 and zero_phase < 0.1 and causal < 0.4 and static > 3.0


@pytest.mark.parametrize('model', ['actual_frame', 'compliance'])
@pytest.mark.parametrize('payload', [None, Payload(0.3, (0.0, 0.02, 0.04))])
@pytest.mark.parametrize('name', ['moving.csv', 'still.csv'])
def test_batch_estimates_of_a_file_are_the_per_sample_ones(data, model, payload, name):
    cal = read_calibration(data / 'cal.yaml')
    robot = Robot.from_file(ARM_URDF, gravity=cal.gravity)
    estimator = WrenchEstimator(robot, cal, model=model)
    samples = read_samples(data / name, robot.joint_names, estimator.sensor_names, loads=False)
    rows = np.arange(0, len(samples), 7)
    many = estimator.estimate_many(samples.positions, samples.readings, payload,
                                   samples.velocities, samples.accelerations)
    for k in rows:
        one = estimator.estimate(
            samples.positions[k], samples.readings[k], payload,
            velocities=None if samples.velocities is None else samples.velocities[k],
            accelerations=None if samples.accelerations is None else samples.accelerations[k])
        np.testing.assert_allclose(many.wrench[k], one.wrench, rtol=1e-9, atol=1e-9)
        assert many.condition[k] == pytest.approx(one.condition, rel=1e-9)


def test_bandwidth_is_an_option_and_is_checked(data, capsys):
    line, _ = estimate(data, capsys, 'positions.csv', '--differentiation-bandwidth', 10)
    assert '10 Hz, 2 filter stages forward and backward' in line
    line, _ = estimate(data, capsys, 'positions.csv', '--differentiation-bandwidth', 10,
                       '--causal')
    assert '10 Hz, 2 causal filter stages as the node, acceleration delay 64 ms' in line
    with pytest.raises(SystemExit) as stop:
        main([str(a) for a in ['estimate', '--urdf', ARM_URDF, '--calibration',
                               data / 'cal.yaml', '--samples', data / 'positions.csv', '--out',
                               data / 'w.csv', '--differentiation-bandwidth', '-1']])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count('\n') == 1 and 'positive number of Hz' in err


def test_fit_refuses_moving_samples_naming_row_and_column(data, capsys):
    code, _, err = run(['fit', *COMMON, '--samples', data / 'moving.csv', '--out',
                        data / 'no.yaml'], capsys)
    assert code == 2 and err.count('\n') == 1
    assert 'row 2, column v:' in err and 'fit calibrates on still samples' in err
    assert not (data / 'no.yaml').exists()


@pytest.mark.parametrize('edit, message', [
    (lambda h, r: (h.replace('v:elbow_joint', 'v:elbow'), r), 'column v:elbow: no joint'),
    (lambda h, r: (h, r[:1] + [r[1].replace(r[1].split(',')[13], 'nan', 1)] + r[2:]),
     'row 3, column v:elbow_joint: nan is not finite'),
    (lambda h, r: (h.replace('v:', 'x:'), r), 'a:<joint> columns without v:<joint>'),
    (lambda h, r: (h, r[:2] + [r[2].replace(r[2].split(',')[7], '9', 1)] + r[3:]),
     'row 4, column q:elbow_joint: joint elbow_joint at 9 is outside its limits'),
])
def test_bad_moving_files_give_one_line_naming_row_and_column(data, capsys, edit, message):
    lines = (data / 'moving.csv').read_text().splitlines()
    head, rows = edit(lines[0], lines[1:5])
    bad = data / 'bad.csv'
    bad.write_text('\n'.join([head, *rows]) + '\n')
    code, _, err = run(['estimate', '--urdf', ARM_URDF, '--calibration', data / 'cal.yaml',
                        '--samples', bad, '--out', data / 'w.csv'], capsys)
    assert code == 2 and err.count('\n') == 1 and message in err, err


@pytest.mark.parametrize('kind, delay', [('inverse_dynamics', '0.0'), ('consistent', '12.9'),
                                         ('observer', '5.0')])
def test_causal_estimators_say_their_delay_and_write_both_outputs(data, capsys, kind, delay):
    code, out, err = run(['estimate', '--urdf', ARM_URDF, '--calibration', data / 'cal.yaml',
                          '--samples', data / 'moving.csv', '--out', data / 'w.csv', '--causal',
                          '--estimator', kind], capsys)
    assert code == 0, err
    said = next(line for line in out.splitlines() if line.startswith('ee_wrench ('))
    assert (f"a 10 N contact step at the stream's 1000 Hz: 50 % delay {delay} ms" in said
            and 'steady state 10.000 N of 10 N' in said)
    assert any(line.startswith('ee_wrench_filtered (') for line in out.splitlines())
    w = np.genfromtxt(data / 'w.csv', delimiter=',', names=True)
    assert {'filtered_fx', 'filtered_tz'} <= set(w.dtype.names)
    # At 1 rad/s with pushes of up to 5 N: inverse dynamics 0.044 N, consistent 0.038 N,
    # observer 0.022 N (the gauges' noise filtered; the pushes rise over seconds).
    assert settled_force_rms(data, 'moving.csv') < 0.05


def test_an_estimator_without_causal_is_one_line(data, capsys):
    code, _, err = run(['estimate', '--urdf', ARM_URDF, '--calibration', data / 'cal.yaml',
                        '--samples', data / 'moving.csv', '--out', data / 'w.csv',
                        '--estimator', 'consistent'], capsys)
    assert code == 2 and err.count('\n') == 1 and 'give --causal too' in err
