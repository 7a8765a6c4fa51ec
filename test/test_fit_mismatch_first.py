"""
A forgotten gravity vector is named first, before any sensor is judged unidentifiable.

Truth: arms with random sensors on tilted mounts, fitted as if upright (no --gravity).
Whichever way fit ends (a refusal in one line, or a calibration with a warning), the
ranked model-mismatch diagnosis must come first and name the gravity vector, with the
vector the data say. Upright data fitted upright are no mismatch: there the base-yaw
sensor is rightly unidentifiable and says so.
"""
import dataclasses

from conftest import ARM_URDF, make_truth_arm, run_cli, SENSORS, TILTED_GRAVITY, TWO_POINT_LOADS
import numpy as np
import pytest

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.samples import write_samples
from torque_calib_ros.core.model.robot import Robot, STANDARD_GRAVITY
from torque_calib_ros.sim import truth

G = 9.80665
FIRST_GRAVITY = '1. gravity vector: gravity '
IDENTIFIABILITY = 'never sees torque about its own axis'
# Within this angle the refitted gravity is the true one (the data determine it to ~0.01 deg).
MAX_GRAVITY_ERROR_DEG = 0.5


def about_y(deg):
    tilt = np.deg2rad(deg)
    return (float(G * np.sin(tilt)), 0.0, float(-G * np.cos(tilt)))


def simulate(layout, gravity, seed, poses=40, noise_columns=True, repeated_poses=True):
    """Calibration samples of a truth arm; optionally without noise columns or repeats."""
    robot, arm = make_truth_arm(ARM_URDF, layout, gravity, seed)
    rng = np.random.default_rng(seed)
    samples = truth.calibration_samples(arm, truth.random_positions(robot, poses, rng),
                                        TWO_POINT_LOADS, rng)
    if not repeated_poses:
        # Each pose once, under one of the loads in turn: a file of independent poses.
        index = np.arange(len(samples))
        samples = samples.subset(index // poses == index % poses % len(TWO_POINT_LOADS))
    if not noise_columns:
        samples = dataclasses.replace(samples, noise=None)
    return robot, samples


def upright_robot():
    return Robot(ARM_URDF.read_text(encoding='utf-8'))   # the user gave no --gravity


def diagnosis(layout, samples):
    """Return (text fit gave first, ranked causes) whether it refused or wrote a calibration."""
    try:
        cal = fit_calibration(upright_robot(), layout, samples)
    except InputError as e:
        text = str(e)
        causes = [part.split(':')[0].split('. ', 1)[1]
                  for part in text.split('most likely first: ')[1].split('; ')
                  if part[:1].isdigit()] if 'most likely first: ' in text else []
        return text, causes
    fitness = cal.goodness_of_fit
    return fitness['summary'], [c['cause'] for c in fitness['causes']]


def fitted_gravity(text):
    return np.array([float(v) for v in text.split(FIRST_GRAVITY)[1].split()[0].split(',')])


def angle_deg(a, b):
    cosine = np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))


@pytest.mark.parametrize('gravity, seed, noise_columns, repeated_poses', [
    (TILTED_GRAVITY, 21, True, True),
    (TILTED_GRAVITY, 21, False, True),
    # Neither noise columns nor repeated poses: the gravity refit bounds the noise.
    (TILTED_GRAVITY, 21, False, False),
    (about_y(30.0), 5, False, False),
    # Tilts about base y: Gauss-Newton from upright alone stopped in a local minimum for
    # seed 3 at 45 deg, and the load records were ranked first.
    (about_y(45.0), 3, True, True),
    (about_y(30.0), 7, True, True),
])
def test_a_forgotten_gravity_vector_is_ranked_first(layout, gravity, seed, noise_columns,
                                                    repeated_poses):
    _, samples = simulate(layout, gravity, seed, noise_columns=noise_columns,
                          repeated_poses=repeated_poses)
    text, causes = diagnosis(layout, samples)
    assert causes and causes[0] == 'gravity vector', text
    assert IDENTIFIABILITY not in text.split(FIRST_GRAVITY)[0], text
    assert angle_deg(fitted_gravity(text), gravity) < MAX_GRAVITY_ERROR_DEG, text


@pytest.mark.parametrize('noise_columns, repeated_poses', [(True, True), (False, True),
                                                           (False, False)])
def test_upright_data_fitted_upright_give_no_mismatch(layout, noise_columns, repeated_poses):
    robot, samples = simulate(layout, STANDARD_GRAVITY, 21, noise_columns=noise_columns,
                              repeated_poses=repeated_poses)
    cal = fit_calibration(robot, layout, samples)
    fitness = cal.goodness_of_fit
    assert not fitness['mismatch'] and fitness['causes'] == [], fitness['summary']
    assert 'does not explain' not in fitness['summary']
    s1 = [s for s in cal.sensors if s.spec.name == 's1'][0]
    # The base yaw of an upright robot is unidentifiable by physics, and still says so.
    assert not s1.identifiable and 'tilt the mount' in s1.reason, s1.reason
    assert not s1.reason.startswith('not judged')


def test_cli_names_the_gravity_vector_first_in_its_one_line_error(layout, tmp_path, capsys):
    gravity = about_y(30.0)
    robot, samples = simulate(layout, gravity, 2, noise_columns=False, repeated_poses=False)
    csv = tmp_path / 'samples.csv'
    write_samples(csv, samples, robot.joint_names, layout.names)
    out = tmp_path / 'cal.yaml'
    code, printed, err = run_cli(['fit', '--urdf', ARM_URDF, '--sensors', SENSORS,
                                  '--samples', csv, '--out', out], capsys)
    assert code == 2 and err.count('\n') == 1 and err.startswith('error: '), err
    assert 'the model does not explain the data' in err and FIRST_GRAVITY in err, err
    assert IDENTIFIABILITY not in err and not out.exists()
    assert angle_deg(fitted_gravity(err), gravity) < MAX_GRAVITY_ERROR_DEG
    code, printed, err = run_cli(['fit', '--urdf', ARM_URDF, '--sensors', SENSORS,
                                  '--samples', csv, '--out', out, '--gravity',
                                  ','.join(repr(g) for g in gravity)], capsys)
    assert code == 0 and 'does not explain' not in printed, err
