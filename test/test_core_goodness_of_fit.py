"""
Goodness of fit: residuals against the noise, and the likely cause of a mismatch named first.

Truth: the bundled arm with Table 1 sensors on a mount tilted 20 deg (GRAVITY). Each
simulated sample is one noisy reading, so its s:<sensor> noise is the sensors' own.
"""
import dataclasses

from conftest import ARM_URDF, SENSORS
import numpy as np
import pytest

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.calibration.goodness_of_fit import repeated_pose_noise
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.samples import write_samples
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.sim import truth
from torque_calib_ros.sim.urdf_errors import perturb_inertials
from torque_calib_ros.tools import cli

GRAVITY = (0.0, -3.354072, -9.215237)
BAR = [(0.0, (0.0, 0.0, 0.0))] + [(0.5, c) for c in truth.CALIBRATION_BAR]
pytestmark = pytest.mark.slow   # a dozen calibrations, about a minute


@pytest.fixture(scope='module')
def data():
    text = ARM_URDF.read_text(encoding='utf-8')
    layout = load_layout(SENSORS)
    robot = Robot(text, GRAVITY)
    arm = truth.TruthArm(robot, robot.resolve_sensors(layout), truth.table1_sensors())
    rng = np.random.default_rng(4)
    positions = truth.random_positions(robot, 100, rng)
    samples = truth.calibration_samples(arm, positions, BAR, rng)
    wrong = Robot(perturb_inertials(text, rng), GRAVITY)
    return {'text': text, 'layout': layout, 'robot': robot, 'wrong': wrong,
            'positions': positions, 'samples': samples}


def causes(cal):
    return [c['cause'] for c in cal.goodness_of_fit['causes']]


def test_the_true_model_explains_the_data(data):
    cal = fit_calibration(data['robot'], data['layout'], data['samples'], link_inertia='urdf')
    fitness = cal.goodness_of_fit
    assert fitness['test'] == 'chi_square' and not fitness['mismatch']
    assert 0.9 < fitness['ratio'] < 1.1
    assert fitness['summary'].startswith('the model explains the data')


def test_wrong_inertials_are_a_mismatch_blamed_on_the_urdf(data):
    cal = fit_calibration(data['wrong'], data['layout'], data['samples'], link_inertia='urdf')
    fitness = cal.goodness_of_fit
    assert fitness['mismatch'] and fitness['ratio'] > 5
    assert causes(cal)[0] == 'URDF inertials'
    assert fitness['causes'][0]['explained'] > 0.9
    assert '--link-inertia identify' in fitness['causes'][0]['advice']
    # Identified, the same data are explained to the noise.
    identified = fit_calibration(data['wrong'], data['layout'], data['samples'])
    assert not identified.goodness_of_fit['mismatch']
    assert identified.goodness_of_fit['ratio'] < 1.1


def test_a_forgotten_gravity_vector_is_named_first(data):
    upright = Robot(data['text'])   # the mount is tilted, the user gave no --gravity
    with pytest.raises(InputError) as error:
        fit_calibration(upright, data['layout'], data['samples'])
    text = str(error.value)
    assert text.startswith('no sensor could be calibrated: the model does not explain the data')
    assert '1. gravity vector: gravity ' in text
    assert 'never sees torque about its own axis' not in text
    fitted = [float(v) for v in text.split('1. gravity vector: gravity ')[1].split()[0].split(',')]
    cosine = np.dot(fitted, GRAVITY) / np.linalg.norm(fitted) / np.linalg.norm(GRAVITY)
    assert np.degrees(np.arccos(min(cosine, 1.0))) < 0.5


def test_a_gravity_vector_half_wrong_is_named_first_and_sensors_not_blamed(data):
    half = np.deg2rad(10.0)
    robot = Robot(data['text'], (0.0, -9.80665 * np.sin(half), -9.80665 * np.cos(half)))
    cal = fit_calibration(robot, data['layout'], data['samples'])
    assert cal.goodness_of_fit['mismatch'] and causes(cal)[0] == 'gravity vector'
    for s in cal.sensors:
        if not s.identifiable:
            assert s.reason.startswith('not judged: the model does not explain the data '
                                       '(most likely the gravity vector')


def test_wrong_load_records_are_named_first(data):
    samples = data['samples']
    bad = dataclasses.replace(samples, load_kg=samples.load_kg.copy())
    bad.load_kg[100:110] = 0.0   # the weight hung, the record says unloaded
    cal = fit_calibration(data['robot'], data['layout'], bad, exclude_outliers=False)
    assert cal.goodness_of_fit['mismatch'] and causes(cal)[0] == 'load records'
    worst = cal.goodness_of_fit['causes'][0]['advice'].split('most in samples ')[1]
    assert all(100 < int(k) <= 110 for k in worst.split(' (')[0].split(', '))
    # By default the outlier search leaves those samples out, and the rest fit the noise.
    cal = fit_calibration(data['robot'], data['layout'], bad)
    assert {e['row'] for e in cal.excluded_samples} >= set(range(102, 112))
    assert not cal.goodness_of_fit['mismatch']


def test_swapped_gauges_are_named_as_the_sensor_layout(data):
    samples = data['samples']
    swapped = dataclasses.replace(samples, readings=samples.readings[:, [0, 1, 2, 4, 3, 5, 6, 7]])
    cal = fit_calibration(data['robot'], data['layout'], swapped)
    assert cal.goodness_of_fit['mismatch'] and causes(cal)[0] == 'sensor layout'


def test_without_noise_columns_repeated_poses_stand_in(data):
    samples = dataclasses.replace(data['samples'], noise=None)
    cal = fit_calibration(data['wrong'], data['layout'], samples, link_inertia='urdf')
    assert cal.goodness_of_fit['test'] == 'repeated_poses'
    assert cal.goodness_of_fit['mismatch'] and causes(cal)[0] == 'URDF inertials'
    good = fit_calibration(data['robot'], data['layout'], samples, link_inertia='urdf')
    assert not good.goodness_of_fit['mismatch'] and good.goodness_of_fit['ratio'] < 1.2


def test_without_noise_or_repeated_poses_the_fit_says_it_cannot_tell(data):
    samples = data['samples']
    single = dataclasses.replace(samples.subset(np.arange(len(samples)) % 3 == 0), noise=None)
    cal = fit_calibration(data['wrong'], data['layout'], single, link_inertia='urdf')
    assert cal.goodness_of_fit['test'] == 'none' and not cal.goodness_of_fit['mismatch']
    assert 'cannot tell misfit from noise' in cal.goodness_of_fit['summary']


def test_repeated_pose_noise_recovers_a_known_sigma():
    rng = np.random.default_rng(0)
    positions = np.repeat(rng.uniform(-1, 1, (200, 3)), 3, axis=0)
    smooth = np.sin(positions[:, :1] * 3)   # misfit: the same at the same pose
    residual = smooth + rng.normal(0.0, [0.1, 0.3], (600, 2))
    np.testing.assert_allclose(repeated_pose_noise(positions, residual), [0.1, 0.3], rtol=0.1)
    assert repeated_pose_noise(positions[::3], residual[::3]) is None


def test_cli_warns_of_a_mismatch_and_refuses_in_one_line(data, tmp_path, capsys):
    csv = tmp_path / 'samples.csv'
    urdf = tmp_path / 'wrong.urdf'
    urdf.write_text(perturb_inertials(data['text'], np.random.default_rng(8)))
    layout = data['layout']
    write_samples(csv, data['samples'], data['robot'].joint_names, layout.names)
    gravity = ','.join(repr(g) for g in GRAVITY)
    out = tmp_path / 'cal.yaml'
    code = cli.main(['fit', '--urdf', str(urdf), '--sensors', str(SENSORS), '--samples',
                     str(csv), '--out', str(out), '--gravity', gravity, '--link-inertia',
                     'urdf'])
    printed = capsys.readouterr().out
    assert code == 0 and 'warning: the model does not explain the data' in printed
    assert '1. URDF inertials' in printed
    code = cli.main(['fit', '--urdf', str(urdf), '--sensors', str(SENSORS), '--samples',
                     str(csv), '--out', str(out), '--gravity', gravity])
    printed = capsys.readouterr().out
    assert code == 0 and 'fit: the model explains the data' in printed
    assert 'identified kg' in printed and 'upper_arm_link' in printed
    code = cli.main(['fit', '--urdf', str(urdf), '--sensors', str(SENSORS), '--samples',
                     str(csv), '--out', str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count('\n') == 1 and '1. gravity vector' in err


def test_links_left_out_are_named_as_the_inertials(data):
    cal = fit_calibration(data['robot'], data['layout'], data['samples'], link_gravity=False,
                          exclude_outliers=False)
    assert cal.goodness_of_fit['mismatch'] and causes(cal)[0] == 'URDF inertials'
    assert 'drop --no-link-gravity' in cal.goodness_of_fit['causes'][0]['advice']


def test_a_mismatch_that_looks_like_many_outliers_is_refused_naming_the_cause(data):
    with pytest.raises(InputError) as refused:
        fit_calibration(data['robot'], data['layout'], data['samples'], link_gravity=False)
    text = str(refused.value)
    assert 'samples look like outliers' in text and '1. URDF inertials' in text
    assert 'drop --no-link-gravity' in text and '\n' not in text
