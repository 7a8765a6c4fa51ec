"""The offline command line: a full run, and one clear line with exit code 2 for bad input."""
import re
import subprocess
import sys

from conftest import ARM_URDF, ROOT, run_cli as run, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest

from torque_calib_ros.tools.cli import main
import yaml

GRAVITY = ','.join(f'{g:.6f}' for g in TILTED_GRAVITY)


@pytest.fixture(scope='module')
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp('cli')
    common = ['--urdf', ARM_URDF, '--sensors', SENSORS, '--gravity', GRAVITY]
    assert main([str(a) for a in ['simulate', *common, '--kind', 'calibration', '--poses', 100,
                                  '--out', d / 'cal.csv']]) == 0
    assert main([str(a) for a in ['simulate', *common, '--kind', 'validation', '--poses', 40,
                                  '--seed', 2, '--out', d / 'val.csv']]) == 0
    assert main([str(a) for a in ['fit', '--urdf', ARM_URDF, '--sensors', SENSORS, '--gravity',
                                  GRAVITY, '--samples', d / 'cal.csv',
                                  '--out', d / 'cal.yaml']]) == 0
    return d


def fit_argv(d, **over):
    args = {'--urdf': ARM_URDF, '--sensors': SENSORS, '--samples': d / 'cal.csv',
            '--out': d / 'out.yaml', '--gravity': GRAVITY}
    args.update(over)
    return ['fit'] + [x for kv in args.items() for x in kv]


def estimate_argv(d, **over):
    args = {'--urdf': ARM_URDF, '--calibration': d / 'cal.yaml', '--samples': d / 'val.csv',
            '--out': d / 'w.csv'}
    args.update(over)
    return ['estimate'] + [x for kv in args.items() for x in kv]


def test_fit_then_estimate_recovers_the_simulated_wrenches(data, capsys):
    code, out, _ = run(fit_argv(data), capsys)
    assert code == 0 and 'model: compliance' in out     # Table 1 sensors have axial terms
    assert out.count(' yes\n') == 8
    code, out, _ = run(estimate_argv(data), capsys)
    assert code == 0
    rms = float(out.split('force RMS (per axis) error against the true_* columns: ')[1].split()[0])
    assert rms < 0.08   # achieved about 0.03 N on 0-5 N pushes
    table = np.genfromtxt(data / 'w.csv', delimiter=',', names=True)
    assert len(table) == 40 and np.all(table['cond'] > 1)


def test_estimate_imports_only_what_it_uses(data):
    """
    Estimate loads no scipy.optimize (identify, plan), rclpy (--bag, --causal), matplotlib.

    Nor rosbags; numba itself imports scipy.linalg's BLAS when it loads its kernels.
    """
    script = ('import sys\n'
              'from torque_calib_ros.tools.cli import main\n'
              f'code = main({[str(a) for a in estimate_argv(data)]!r})\n'
              'names = {".".join(m.split(".")[:k]) for m in sys.modules for k in (1, 2)}\n'
              'print(code, *sorted(names & '
              "{'scipy.optimize', 'scipy.stats', 'rclpy', 'matplotlib', 'rosbags', "
              "'sensor_msgs'}))\n")
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert done.stdout.splitlines()[-1] == '0', done.stdout + done.stderr


def test_base_frame_output_is_the_rotated_ee_output(data, capsys):
    run(estimate_argv(data, **{'--out': data / 'ee.csv'}), capsys)
    run(estimate_argv(data, **{'--out': data / 'base.csv', '--frame': 'base'}), capsys)
    ee = np.genfromtxt(data / 'ee.csv', delimiter=',', names=True)
    base = np.genfromtxt(data / 'base.csv', delimiter=',', names=True)
    for a, b in (('fx', 'fy'), ('tx', 'ty')):
        assert not np.allclose(ee[a], base[a])
    f_ee = np.stack([ee['fx'], ee['fy'], ee['fz']], 1)
    f_base = np.stack([base['fx'], base['fy'], base['fz']], 1)
    np.testing.assert_allclose(np.linalg.norm(f_ee, axis=1), np.linalg.norm(f_base, axis=1),
                               rtol=1e-4, atol=1e-5)


def test_calibration_file_is_complete_and_explicit(data):
    doc = yaml.safe_load((data / 'cal.yaml').read_text())
    assert doc['format'] == 'torque_calib_ros/calibration' and doc['version'] == 1
    assert doc['robot']['ee_frame'] == 'tool0' and doc['robot']['base_frame'] == 'base_link'
    assert len(doc['robot']['urdf_sha256']) == 64
    np.testing.assert_allclose(doc['gravity'], TILTED_GRAVITY, atol=1e-6)
    for s in doc['sensors']:
        assert set(s['nominal_frame']) == {'parent', 'xyz', 'rpy'}
        assert s['gamma'] > 0 and len(s['compliance']) == 6
    assert not list(data.glob('.cal.yaml.*')), 'temporary file left behind'


def bad_csv(data, name, edit):
    lines = (data / 'cal.csv').read_text().splitlines()
    lines = edit(lines)
    path = data / name
    path.write_text('\n'.join(lines) + '\n')
    return path


@pytest.mark.parametrize('case, expected', [
    ('malformed_yaml', 'malformed YAML'),
    ('unknown_joint', "unknown joint 'wrist_9_joint'"),
    ('unknown_link', "unknown link 'no_link'"),
    ('duplicate_names', "duplicate sensor name 's2'"),
    ('nan_sample', 'is not finite'),
    ('missing_column', 'missing columns z:s3'),
    ('too_few', 'too few samples: 5'),
    ('bad_gravity', None),
    ('not_utf8', 'not UTF-8 text'),
    ('repeated_column', 'repeated columns z:s1'),
    ('negative_load', 'load_kg -0.5 is negative'),
])
def test_fit_bad_input_is_one_line_and_exit_2(data, capsys, case, expected):
    over = {}
    if case in ('malformed_yaml', 'unknown_joint', 'unknown_link', 'duplicate_names'):
        text = SENSORS.read_text()
        text = {'malformed_yaml': text.replace('\nsensors:', '\nsensors: [', 1),
                'unknown_joint': text.replace('wrist_3_joint', 'wrist_9_joint'),
                'unknown_link': text.replace('link: forearm_link', 'link: no_link'),
                'duplicate_names': text.replace('name: s3', 'name: s2')}[case]
        (data / f'{case}.yaml').write_text(text)
        over['--sensors'] = data / f'{case}.yaml'
    elif case == 'nan_sample':
        over['--samples'] = bad_csv(data, 'nan.csv', lambda ls: ls[:3] + [
            ls[3].rsplit(',', 1)[0] + ',nan'] + ls[4:])
    elif case == 'missing_column':
        def drop(ls):
            k = ls[0].split(',').index('z:s3')
            return [','.join(v for i, v in enumerate(line.split(',')) if i != k) for line in ls]
        over['--samples'] = bad_csv(data, 'missing.csv', drop)
    elif case == 'too_few':
        over['--samples'] = bad_csv(data, 'few.csv', lambda ls: ls[:6])
    elif case == 'bad_gravity':
        over['--gravity'] = '0,0'
    elif case == 'not_utf8':
        latin1 = '# Gr\xf6\xdfe\n'.encode('latin-1')
        (data / 'latin1.yaml').write_bytes(SENSORS.read_bytes() + latin1)
        over['--sensors'] = data / 'latin1.yaml'
    elif case == 'repeated_column':
        over['--samples'] = bad_csv(data, 'repeated.csv', lambda ls: [
            ls[0] + ',z:s1'] + [line + ',0' for line in ls[1:]])
    elif case == 'negative_load':
        def negative(ls):
            row = ls[150].split(',')
            row[1] = '-0.5'
            return ls[:150] + [','.join(row)] + ls[151:]
        over['--samples'] = bad_csv(data, 'negative.csv', negative)
    out_file = data / f'{case}.out.yaml'
    over['--out'] = out_file
    if case == 'bad_gravity':
        with pytest.raises(SystemExit) as stop:
            run(fit_argv(data, **over), capsys)
        code, err = stop.value.code, capsys.readouterr().err
        expected = 'gravity must be 3 finite numbers'
    else:
        code, out, err = run(fit_argv(data, **over), capsys)
    assert code == 2
    assert err.count('\n') == 1 and err.startswith('error: ') and expected in err, err
    assert 'Traceback' not in err
    assert not out_file.exists()


def test_estimate_refuses_a_calibration_for_another_robot(data, capsys, tmp_path):
    other = tmp_path / 'other.urdf'
    other.write_text(ARM_URDF.read_text().replace('mass value="2.275"', 'mass value="2.5"'))
    assert 'mass value="2.5"' in other.read_text()
    code, _, err = run(estimate_argv(data, **{'--urdf': other}), capsys)
    assert code == 2 and 'calibration is for another robot' in err and err.count('\n') == 1


@pytest.mark.parametrize('edit, expected', [
    (lambda d: d.update(format='something_else'), 'not a torque_calib_ros calibration'),
    (lambda d: d.update(version=7), 'version 7 is not supported'),
    (lambda d: d['sensors'][2].update(compliance=[1, 2, 3]), 'compliance must be a list of 6'),
    (lambda d: d['sensors'][1].update(gamma=float('nan')), 'gamma must be a finite number'),
    (lambda d: d['sensors'][4].pop('bias'), "missing key 'bias'"),
    (lambda d: d['sensors'][3].update(residual_rms=0.0), 'residual_rms must be positive'),
    (lambda d: d.update(held_out_force_rms={'compliance': 'x'}), 'must be a finite number'),
    (lambda d: d.update(sensors='none'), 'sensors has the wrong type'),
    (lambda d: d['sensors'][0]['nominal_frame'].update(xyz=[0, 0]), 'xyz must be a list of 3'),
])
def test_estimate_rejects_a_damaged_calibration(data, capsys, tmp_path, edit, expected):
    doc = yaml.safe_load((data / 'cal.yaml').read_text())
    edit(doc)
    path = tmp_path / 'damaged.yaml'
    path.write_text(yaml.safe_dump(doc))
    code, _, err = run(estimate_argv(data, **{'--calibration': path}), capsys)
    assert code == 2 and expected in err and err.count('\n') == 1, err


def test_estimate_rejects_nan_readings(data, capsys):
    path = data / 'val_nan.csv'
    lines = (data / 'val.csv').read_text().splitlines()
    head = lines[0].split(',')
    row = lines[5].split(',')
    row[head.index('z:s4')] = 'inf'
    path.write_text('\n'.join(lines[:5] + [','.join(row)] + lines[6:]) + '\n')
    code, _, err = run(estimate_argv(data, **{'--samples': path}), capsys)
    assert code == 2 and 'row 6, column z:s4: inf is not finite' in err


def test_excel_style_csv_and_estimation_without_load_columns(data, capsys):
    """A byte-order mark, a trailing blank line and no load columns are all fine."""
    lines = (data / 'val.csv').read_text().splitlines()
    head = lines[0].split(',')
    keep = [k for k, h in enumerate(head) if not h.startswith('load_')]
    rows = [','.join(line.split(',')[k] for k in keep) for line in lines]
    path = data / 'excel.csv'
    path.write_text('\ufeff' + '\n'.join(rows) + '\n\n')
    code, out, err = run(estimate_argv(data, **{'--samples': path}), capsys)
    assert code == 0, err
    assert 'wrote' in out and '40 wrenches' in out


@pytest.mark.parametrize('value', ['0', '-1', 'x'])
def test_max_condition_below_one_is_refused(data, capsys, value):
    with pytest.raises(SystemExit) as stop:
        run(estimate_argv(data, **{'--max-condition': value}), capsys)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count('\n') == 1 and '--max-condition' in err


def test_upright_robot_fit_reports_instead_of_crashing(tmp_path, capsys):
    common = ['--urdf', ARM_URDF, '--sensors', SENSORS]
    assert main([str(a) for a in ['simulate', *common, '--kind', 'calibration',
                                  '--out', tmp_path / 's.csv']]) == 0
    capsys.readouterr()
    code, out, err = run(['fit', *common, '--samples', tmp_path / 's.csv',
                          '--out', tmp_path / 'c.yaml'], capsys)
    assert code == 0, err
    assert 's1' in out and 'tilt the mount' in out
    assert 'axial sensitivity assumed zero' in out
    assert 'warning:' in out and 'estimate --force-only needs 3' in out


def test_plan_writes_poses_and_names_the_traps(tmp_path, capsys):
    code, out, err = run(['plan', '--urdf', ARM_URDF, '--sensors', SENSORS, '-n', 20,
                          '--out', tmp_path / 'poses.yaml'], capsys)
    assert code == 0, err
    # Upright, one load point: the base yaw and the last wrist sensor are said to fail.
    assert re.search(r'^s1 .*NO: never sees torque about its own axis', out, re.M)
    assert re.search(r'^s6 .*NO: every load has its centre of mass on one line', out, re.M)
    assert 'the weight is moved 1 times' in out
    poses = yaml.safe_load((tmp_path / 'poses.yaml').read_text())['poses']
    assert len(poses) == 20 and poses[0]['load_kg'] == 0.0
    code, out, err = run(['plan', '--urdf', ARM_URDF, '--sensors', SENSORS, '-n', 40,
                          '--gravity', GRAVITY, '--load-com', '0.1,0,0.03',
                          '--load-com', '0,0.1,0.03', '--compare-random', 40,
                          '--limits', 'shoulder_pan_joint=-2,2', '--out', tmp_path / 'p2.yaml'],
                         capsys)
    assert code == 0, err
    assert out.count('  yes') == 8 and 'against 40 random poses: standard-error ratio' in out
    q = [p['q']['shoulder_pan_joint'] for p in
         yaml.safe_load((tmp_path / 'p2.yaml').read_text())['poses']]
    assert max(abs(v) for v in q) <= 2.0


@pytest.mark.parametrize('extra, message', [
    (['--limits', 'elbow_joint'], 'need joint=lo,hi'),
    (['--limits', 'knee=0,1'], "unknown joint 'knee'"),
    (['--load-com', '0.1,0'], '--load-com must be 3 finite numbers'),
    (['-n', 3], '-n must be at least 12'),
])
def test_plan_bad_input(tmp_path, capsys, extra, message):
    try:
        code, _, err = run(['plan', '--urdf', ARM_URDF, '--sensors', SENSORS,
                            '--out', tmp_path / 'p.yaml', *extra], capsys)
    except SystemExit as stop:   # a usage error, from argparse
        code, err = stop.code, capsys.readouterr().err
    assert code == 2 and message in err and len(err.splitlines()) == 1


def test_report_command(data, capsys):
    code, out, err = run(['report', '--urdf', ARM_URDF, '--calibration', data / 'cal.yaml',
                          '--samples', data / 'cal.csv', '--validation', data / 'val.csv',
                          '--out', data / 'report.png'], capsys)
    assert code == 0, err
    rms = float(out.split('validation force RMS (per axis) error ')[1].split()[0])
    assert rms < 0.08
    assert (data / 'report.png').read_bytes()[:4] == b'\x89PNG'
    code, _, err = run(['report', '--urdf', ARM_URDF, '--calibration', data / 'cal.yaml',
                        '--samples', data / 'cal.csv', '--validation', data / 'cal.csv',
                        '--out', data / 'r.png'], capsys)
    assert code == 2 and 'no true_fx..true_tz columns' in err
