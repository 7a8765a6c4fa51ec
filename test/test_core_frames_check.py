"""
A calibration that cannot be right is refused on load (issue 20 part 3).

Each joint sensor's nominal frame z must be its URDF joint's axis, in the joint frame, as
the layout resolves {name, joint}: a hand-edited `nominal_frame` is one line naming the
sensor and exit 2 from `estimate`, while every untouched calibration (fitted or nominal,
signed axes, locked joints) still loads.
"""
import io

from conftest import ARM_URDF, MIXED_AXES_URDF, ROOT, run_cli as run, SENSORS
import numpy as np
import pytest

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.sensor_model.nominal import nominal_calibration
from torque_calib_ros.tools.cli import main
import yaml

EXAMPLE = ROOT / 'config' / 'example'
GRAVITY = '0,-3.354072,-9.215237'
PANDA_URDF = ROOT / 'test' / 'data' / 'panda7.urdf'
PANDA_SENSORS = ROOT / 'test' / 'data' / 'panda7_sensors.yaml'
HALF_PI = float(np.pi / 2)


@pytest.fixture(scope='module')
def fitted(tmp_path_factory):
    """Fit the bundled example's calibration, as `fit` writes it."""
    path = tmp_path_factory.mktemp('frames') / 'cal.yaml'
    assert run_quiet(['fit', '--urdf', ARM_URDF, '--sensors', SENSORS, '--samples',
                      EXAMPLE / 'calibration_samples.csv', '--gravity', GRAVITY,
                      '--link-inertia', 'urdf', '--out', path]) == 0
    return path


def run_quiet(argv):
    return main([str(a) for a in argv], out=io.StringIO())


def estimate(calibration, capsys, tmp_path, urdf=ARM_URDF):
    return run(['estimate', '--urdf', urdf, '--calibration', calibration, '--samples',
                EXAMPLE / 'validation_samples.csv', '--out', tmp_path / 'w.csv'], capsys)


def edited(source, tmp_path, name, **frame):
    doc = yaml.safe_load(source.read_text())
    sensor = next(s for s in doc['sensors'] if s['name'] == name)
    sensor['nominal_frame'].update(frame)
    path = tmp_path / 'edited.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_an_untouched_fitted_calibration_loads(fitted, capsys, tmp_path):
    code, out, err = estimate(fitted, capsys, tmp_path)
    assert code == 0, err
    assert 'force RMS (per axis) error against the true_* columns' in out


@pytest.mark.parametrize('name, rpy, expected', [
    ('s2', [0.0, 0.0, 0.0], 'sensor s2: nominal frame z (0, 0, 1) is not joint '
     "shoulder_lift_joint's axis (0, 1, 0) in the URDF: "),
    ('s1', [-HALF_PI, 0.0, 0.0], 'sensor s1: nominal frame z (0, 1, 0) is not joint '
     "shoulder_pan_joint's axis (0, 0, 1) in the URDF: "),
    # z reversed: the same line, the opposite direction (the URDF's sign counts).
    ('s3', [HALF_PI, 0.0, 0.0], 'sensor s3: nominal frame z (0, -1, 0) is not joint '
     "elbow_joint's axis (0, 1, 0) in the URDF: "),
])
def test_a_hand_edited_joint_frame_is_one_line_and_exit_2(fitted, capsys, tmp_path, name, rpy,
                                                          expected):
    code, out, err = estimate(edited(fitted, tmp_path, name, rpy=rpy), capsys, tmp_path)
    assert code == 2
    assert err.startswith('error: ' + expected), err
    assert err.count('\n') == 1 and 'Traceback' not in err
    assert not (tmp_path / 'w.csv').exists()


def test_a_frame_in_a_link_the_joint_does_not_move_is_refused(fitted, capsys, tmp_path):
    code, _, err = estimate(edited(fitted, tmp_path, 's2', parent='forearm_link'), capsys,
                            tmp_path)
    assert code == 2 and err.count('\n') == 1
    assert 'sensor s2: nominal frame parent forearm_link is not moved by joint ' \
        'shoulder_lift_joint' in err


def test_a_small_edit_within_the_tolerance_still_loads(fitted, capsys, tmp_path):
    doc = yaml.safe_load(fitted.read_text())
    rpy = next(s for s in doc['sensors'] if s['name'] == 's2')['nominal_frame']['rpy']
    path = edited(fitted, tmp_path, 's2', rpy=[rpy[0] + 1e-9, rpy[1], rpy[2]])
    assert estimate(path, capsys, tmp_path)[0] == 0
    path = edited(fitted, tmp_path, 's2', rpy=[rpy[0] + 1e-4, rpy[1], rpy[2]])
    code, _, err = estimate(path, capsys, tmp_path)
    assert code == 2 and 'sensor s2: nominal frame z' in err


def test_link_sensors_and_the_z_rotation_are_free(fitted, capsys, tmp_path):
    """A rotation about z keeps the axis; a link sensor's frame is its own (not checked)."""
    doc = yaml.safe_load(fitted.read_text())
    s1 = next(s for s in doc['sensors'] if s['name'] == 's1')
    assert s1['nominal_frame']['rpy'] == [0.0, 0.0, 0.0] or np.allclose(
        s1['nominal_frame']['rpy'], 0.0)
    path = edited(fitted, tmp_path, 's1', rpy=[0.0, 0.0, 0.3])
    assert estimate(path, capsys, tmp_path)[0] == 0
    path = edited(fitted, tmp_path, 'upper_arm_bend', rpy=[0.0, 1.2, 0.0])
    assert estimate(path, capsys, tmp_path)[0] == 0


@pytest.mark.parametrize('urdf, sensors', [(ARM_URDF, SENSORS), (MIXED_AXES_URDF, SENSORS),
                                           (PANDA_URDF, PANDA_SENSORS)])
def test_untouched_calibrations_load_on_signed_axes_and_locked_joints(tmp_path, urdf, sensors):
    layout = load_layout(sensors)
    robot = Robot.from_file(urdf, locked_joints=dict(layout.locked_joints))
    write_calibration(tmp_path / 'c.yaml', nominal_calibration(robot, layout))
    cal = read_calibration(tmp_path / 'c.yaml')
    cal.check_robot(robot)
    WrenchEstimator(robot, cal)


def test_the_estimator_refuses_it_too(tmp_path):
    layout = load_layout(SENSORS)
    robot = Robot.from_file(MIXED_AXES_URDF)
    write_calibration(tmp_path / 'c.yaml', nominal_calibration(robot, layout))
    # The mixed-axes arm's elbow turns about -y: a calibration made with +y is wrong there.
    doc = yaml.safe_load((tmp_path / 'c.yaml').read_text())
    elbow = next(s for s in doc['sensors'] if s['name'] == 's3')
    elbow['nominal_frame']['rpy'] = [-HALF_PI, 0.0, 0.0]
    (tmp_path / 'c.yaml').write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(InputError, match=r'^sensor s3: nominal frame z \(0, 1, 0\) is not '
                       r"joint elbow_joint's axis \(0, -1, 0\) in the URDF: "):
        WrenchEstimator(robot, read_calibration(tmp_path / 'c.yaml'))
