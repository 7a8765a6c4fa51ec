"""The offline command line: a full run, and one clear line with exit code 2 for bad input."""
from contextlib import nullcontext

from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest

from torque_calib_ros.cli import main
import yaml

GRAVITY = ','.join(f'{g:.6f}' for g in TILTED_GRAVITY)


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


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
    rms = float(out.split('force RMS error against the true_* columns: ')[1].split()[0])
    assert rms < 0.3
    table = np.genfromtxt(data / 'w.csv', delimiter=',', names=True)
    assert len(table) == 40 and np.all(table['cond'] > 1)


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
    out_file = data / f'{case}.out.yaml'
    over['--out'] = out_file
    with pytest.raises(SystemExit) if case == 'bad_gravity' else nullcontext():
        code, out, err = run(fit_argv(data, **over), capsys)
    if case == 'bad_gravity':
        assert 'gravity must be 3 finite numbers' in capsys.readouterr().err
        return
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
