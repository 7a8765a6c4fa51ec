"""
The nominal calibration (issue 20): factory-calibrated joint torques, a per-sensor sign.

Readings that are exactly each sensor's nominal torque (compliance row [0, 0, 0, 0, 0, 1],
the links' weight included) give back the wrench through `nominal` + `estimate`; with
`sign: -1` on two sensors and those columns negated, the same wrench. `simulate` takes any
layout (a 7-sensor Panda here), not only the 8 rows of Table 1.
"""
from conftest import ARM_URDF, ROOT, run_cli as run, SENSORS
import numpy as np
import pytest

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.files.samples import read_samples, Samples, write_samples
from torque_calib_ros.core.model.layout import load_layout, load_yaml, parse_layout
from torque_calib_ros.core.model.robot import LoadModel, Robot
from torque_calib_ros.core.sensor_model.actual_frame import actual_frame_from_compliance
from torque_calib_ros.core.sensor_model.nominal import DEFAULT_NOISE, nominal_calibration
from torque_calib_ros.sim import truth
from torque_calib_ros.tools.validation import TRUTH_COLUMNS, WRENCH_COLUMNS
import yaml

PANDA_URDF = ROOT / 'test' / 'data' / 'panda7.urdf'
PANDA_SENSORS = ROOT / 'test' / 'data' / 'panda7_sensors.yaml'
REVERSED = ('s2', 's5')   # the sensors given sign -1 in the copy of the layout
POSES = 30
# No damping: the exact solve, whatever the pose's condition number.
NO_DAMPING = ['--max-condition', '1e12']


def nominal_readings(urdf, sensors, poses, seed, gravity=None):
    """Random poses and wrenches; each gauge = the torque about its nominal z axis."""
    layout = load_layout(sensors)
    robot = Robot.from_file(urdf, locked_joints=dict(layout.locked_joints),
                            **({} if gravity is None else {'gravity': gravity}))
    loads = LoadModel(robot, layout)
    rng = np.random.default_rng(seed)
    positions = truth.random_positions(robot, poses, rng)
    wrenches = truth.random_wrenches(poses, rng, max_force=20.0, max_moment=2.0)
    readings = []
    for q, w in zip(positions, wrenches):
        kin = loads.evaluate(robot.configuration(q))
        load = kin.wrench_maps() @ kin.base_from_ee(w) + kin.link_load
        readings.append(load[:, 5])
    samples = Samples(np.arange(poses, dtype=float), np.zeros(poses), np.zeros((poses, 3)),
                      positions, np.array(readings))
    return robot, layout, samples, wrenches


def write(path, robot, layout, samples, wrenches):
    write_samples(path, samples, robot.joint_names, layout.names,
                  extra={c: wrenches[:, k] for k, c in enumerate(TRUTH_COLUMNS)})


def estimated(path):
    table = np.genfromtxt(path, delimiter=',', names=True)
    return np.column_stack([table[c] for c in WRENCH_COLUMNS])


def reversed_layout(tmp_path):
    doc = load_yaml(SENSORS)
    for s in doc['sensors']:
        if s['name'] in REVERSED:
            s['sign'] = -1
    path = tmp_path / 'sensors_reversed.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture(scope='module')
def arm(tmp_path_factory):
    d = tmp_path_factory.mktemp('nominal')
    robot, layout, samples, wrenches = nominal_readings(ARM_URDF, SENSORS, POSES, seed=20)
    write(d / 'plain.csv', robot, layout, samples, wrenches)
    flipped = samples.readings.copy()
    for name in REVERSED:
        flipped[:, layout.names.index(name)] *= -1.0
    write(d / 'flipped.csv', robot, layout,
          Samples(samples.stamp, samples.load_kg, samples.load_com, samples.positions, flipped),
          wrenches)
    return d, wrenches


def nominal_then_estimate(d, sensors, samples, name, capsys, urdf=ARM_URDF, extra=()):
    code, out, err = run(['nominal', '--urdf', urdf, '--sensors', sensors,
                          '--out', d / f'{name}.yaml', *extra], capsys)
    assert code == 0, err
    assert f'wrote {d / name}.yaml' in out
    code, out, err = run(['estimate', '--urdf', urdf, '--calibration', d / f'{name}.yaml',
                          '--samples', samples, '--out', d / f'{name}_wrench.csv', *NO_DAMPING],
                         capsys)
    assert code == 0, err
    return estimated(d / f'{name}_wrench.csv'), out


def test_nominal_plus_estimate_recovers_the_wrench(arm, capsys):
    d, wrenches = arm
    wrench, out = nominal_then_estimate(d, SENSORS, d / 'plain.csv', 'plain', capsys)
    assert 'model compliance' in out
    np.testing.assert_allclose(wrench, wrenches, rtol=0, atol=1e-6)


def test_sign_minus_one_is_the_column_negated_by_hand(arm, tmp_path, capsys):
    d, wrenches = arm
    plain, _ = nominal_then_estimate(d, SENSORS, d / 'plain.csv', 'plain_again', capsys)
    flipped, _ = nominal_then_estimate(d, reversed_layout(tmp_path), d / 'flipped.csv',
                                       'flipped', capsys)
    np.testing.assert_allclose(flipped, plain, rtol=0, atol=1e-9)
    np.testing.assert_allclose(flipped, wrenches, rtol=0, atol=1e-6)
    # Without the sign the negated columns give another wrench.
    unsigned, _ = nominal_then_estimate(d, SENSORS, d / 'flipped.csv', 'unsigned', capsys)
    assert np.abs(unsigned - wrenches).max() > 1.0


def test_the_calibration_is_what_the_issue_asks(tmp_path, capsys):
    out_path = tmp_path / 'nominal.yaml'
    code, out, _ = run(['nominal', '--urdf', ARM_URDF, '--sensors', reversed_layout(tmp_path),
                        '--out', out_path, '--gravity', '0,-3.354072,-9.215237',
                        '--noise', '0.05'], capsys)
    assert code == 0 and 'sign -1: s2, s5' in out
    cal = read_calibration(out_path)
    assert cal.model == 'compliance' and cal.link_gravity and cal.samples == 0
    np.testing.assert_allclose(cal.gravity, [0, -3.354072, -9.215237])
    robot = Robot.from_file(ARM_URDF, gravity=cal.gravity)
    cal.check_robot(robot)
    for s in cal.sensors:
        sign = -1 if s.spec.name in REVERSED else 1
        assert s.spec.sign == sign and s.identifiable and s.spec.link is not None
        np.testing.assert_array_equal(s.compliance, [0, 0, 0, 0, 0, sign])
        assert s.bias == 0.0 and s.bias_actual_frame == 0.0 and s.crosstalk_percent == 0.0
        assert s.residual_rms == 0.05 and s.residual_rms_actual_frame == 0.05
        frame = actual_frame_from_compliance(s.compliance)
        assert s.frame.gamma == frame.gamma == 1.0
        assert s.frame.alpha_x == frame.alpha_x == (np.pi if sign < 0 else 0.0)
        assert s.frame.alpha_y == s.frame.l_x == s.frame.l_y == 0.0
    doc = yaml.safe_load(out_path.read_text())
    assert [s['sign'] for s in doc['sensors']] == [
        -1 if s['name'] in REVERSED else 1 for s in doc['sensors']]


def test_the_sign_survives_the_calibration_file(tmp_path):
    layout = load_layout(reversed_layout(tmp_path))
    robot = Robot.from_file(ARM_URDF)
    cal = nominal_calibration(robot, layout)
    assert all(s.residual_rms == DEFAULT_NOISE for s in cal.sensors)
    write_calibration(tmp_path / 'c.yaml', cal)
    back = read_calibration(tmp_path / 'c.yaml')
    assert [s.spec for s in back.sensors] == [s.spec for s in cal.sensors]
    assert [s.spec.sign for s in back.sensors] == [s.sign for s in layout.sensors]
    # A calibration written before the sign existed reads as +1.
    doc = yaml.safe_load((tmp_path / 'c.yaml').read_text())
    for s in doc['sensors']:
        del s['sign']
    (tmp_path / 'old.yaml').write_text(yaml.safe_dump(doc, sort_keys=False))
    assert all(s.spec.sign == 1 for s in read_calibration(tmp_path / 'old.yaml').sensors)
    doc['sensors'][3]['sign'] = 0.5
    (tmp_path / 'bad.yaml').write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(InputError, match=r"sensor 's4': sign must be 1 or -1"):
        read_calibration(tmp_path / 'bad.yaml')


@pytest.mark.parametrize('sign', [0, 2, -2, 0.5, True, 'minus', None, [-1]])
def test_a_sign_other_than_plus_or_minus_one_is_one_line_naming_the_sensor(sign):
    doc = {'ee_frame': 'tool0', 'sensors': [{'name': 'tau2', 'joint': 'j2', 'sign': sign}]}
    with pytest.raises(InputError) as e:
        parse_layout(doc, 'layout.yaml')
    assert "sensor 'tau2': sign must be 1 or -1" in str(e.value)
    assert '\n' not in str(e.value)


def test_sign_is_accepted_on_both_forms():
    doc = {'ee_frame': 'tool0', 'sensors': [
        {'name': 'a', 'joint': 'j1', 'sign': -1},
        {'name': 'b', 'link': 'l1', 'xyz': [0, 0, 0.1], 'rpy': [0, 0, 0], 'sign': 1.0},
        {'name': 'c', 'joint': 'j2'}]}
    assert [s.sign for s in parse_layout(doc, 'x').sensors] == [-1, 1, 1]


def test_nominal_bad_input_is_one_line(tmp_path, capsys):
    for extra, expected in ((['--noise', '0'], 'must be a positive number'),
                            (['--gravity', '0,0'], 'gravity must be 3 finite numbers')):
        with pytest.raises(SystemExit) as stop:   # a usage error, from argparse
            run(['nominal', '--urdf', ARM_URDF, '--sensors', SENSORS,
                 '--out', tmp_path / 'c.yaml', *extra], capsys)
        err = capsys.readouterr().err
        assert stop.value.code == 2 and expected in err and err.count('\n') == 1
    bad = tmp_path / 'bad.yaml'
    bad.write_text('ee_frame: tool0\nsensors:\n  - {name: s1, joint: shoulder_pan_joint, '
                   'sign: 2}\n')
    code, _, err = run(['nominal', '--urdf', ARM_URDF, '--sensors', bad,
                        '--out', tmp_path / 'c.yaml'], capsys)
    assert code == 2 and err.startswith('error: ') and "'s1': sign must be 1 or -1" in err
    assert err.count('\n') == 1 and not (tmp_path / 'c.yaml').exists()


def test_nominal_on_a_panda_with_locked_fingers(tmp_path, capsys):
    robot, layout, samples, wrenches = nominal_readings(PANDA_URDF, PANDA_SENSORS, 20, seed=3)
    write(tmp_path / 'panda.csv', robot, layout, samples, wrenches)
    wrench, _ = nominal_then_estimate(tmp_path, PANDA_SENSORS, tmp_path / 'panda.csv', 'panda',
                                      capsys, urdf=PANDA_URDF)
    # 7 rows for 6 unknowns: exact data, exact wrench.
    np.testing.assert_allclose(wrench, wrenches, rtol=0, atol=1e-6)
    assert read_calibration(tmp_path / 'panda.yaml').locked_joints == {
        'panda_finger_joint1': 0.04, 'panda_finger_joint2': 0.04}


@pytest.mark.parametrize('kind', ['calibration', 'validation', 'motion'])
def test_simulate_takes_a_layout_other_than_table_1(tmp_path, capsys, kind):
    path = tmp_path / f'{kind}.csv'
    code, out, err = run(['simulate', '--urdf', PANDA_URDF, '--sensors', PANDA_SENSORS,
                          '--kind', kind, '--poses', 20, '--out', path], capsys)
    assert code == 0, err
    assert 'Traceback' not in err
    assert out.startswith('sensors: 7 sensors with random actual frames (seed 0): '
                          'Table 1 has 8 rows\n')
    layout = load_layout(PANDA_SENSORS)
    robot = Robot.from_file(PANDA_URDF, locked_joints=dict(layout.locked_joints))
    samples = read_samples(path, robot.joint_names, layout.names, extra=(
        () if kind == 'calibration' else TRUTH_COLUMNS))
    assert samples.readings.shape == (20 * (3 if kind == 'calibration' else 1), 7)
    assert np.isfinite(samples.readings).all()


def test_simulate_with_table_1_says_nothing_new(tmp_path, capsys):
    code, out, _ = run(['simulate', '--urdf', ARM_URDF, '--sensors', SENSORS, '--kind',
                        'validation', '--poses', 3, '--out', tmp_path / 'v.csv'], capsys)
    assert code == 0 and not out.startswith('sensors:')


def test_layout_sensors_are_the_same_for_one_layout():
    a, text = truth.layout_sensors(7)
    b, _ = truth.layout_sensors(7)
    assert 'random actual frames' in text
    np.testing.assert_array_equal([s.compliance for s in a], [s.compliance for s in b])
    table, text = truth.layout_sensors(8)
    assert 'Table 1' in text
    np.testing.assert_array_equal([s.compliance for s in table], truth.TABLE1)


def test_the_simulated_driver_reports_with_the_layouts_sign(tmp_path):
    """A sign: -1 sensor's simulated reading is the sign +1 one negated, noise and all."""
    flipped = tmp_path / 'flipped.yaml'
    text = SENSORS.read_text()
    flipped.write_text(text.replace('joint: shoulder_lift_joint',
                                    'joint: shoulder_lift_joint\n    sign: -1', 1))
    robot = Robot.from_file(ARM_URDF)
    sensors = truth.table1_sensors(0.01, np.random.default_rng(3))
    plain = truth.TruthArm(robot, load_layout(SENSORS), sensors)
    signed = truth.TruthArm(robot, load_layout(flipped), sensors)
    assert signed.loads.layout.sensors[1].sign == -1
    q = np.array([0.3, -1.2, 1.4, -0.9, 1.1, 0.4])
    push = np.array([1.0, -2.0, 3.0, 0.1, 0.0, -0.2])
    a = plain.readings(q, wrench_ee=push, rng=np.random.default_rng(1))
    b = signed.readings(q, wrench_ee=push, rng=np.random.default_rng(1))
    np.testing.assert_allclose(np.delete(b, 1), np.delete(a, 1), rtol=0, atol=1e-12)
    clean_a = plain.readings(q, wrench_ee=push)
    clean_b = signed.readings(q, wrench_ee=push)
    assert clean_b[1] == pytest.approx(-clean_a[1], abs=1e-12)
    # Its oracle calibration reads the negated gauge: the same wrench from either.
    w_a = WrenchEstimator(robot, plain.oracle_calibration()).estimate(q, clean_a).wrench
    w_b = WrenchEstimator(robot, signed.oracle_calibration()).estimate(q, clean_b).wrench
    np.testing.assert_allclose(w_b, w_a, rtol=0, atol=1e-9)
    np.testing.assert_allclose(w_a, push, rtol=0, atol=1e-6)
