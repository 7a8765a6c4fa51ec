"""
Locked joints: a 7-DOF arm whose gripper fingers are not in the joint states.

The truth is the whole robot with the fingers held open; one calibration gets the full
data (finger columns included), the other the data a real driver gives (no finger
columns) with the fingers locked in the sensor layout. With the URDF's inertials both must
give the same calibration to rounding; with the links identified the locked model holds
the fingers inside the hand's body (one body fewer to identify), so they agree to the
noise. A joint that is neither in the data nor locked stays an error naming it.
"""
import dataclasses

from conftest import ROOT, TILTED_GRAVITY, TWO_POINT_LOADS
import numpy as np
import pytest

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.files.samples import read_samples, write_samples
from torque_calib_ros.core.model.layout import load_layout, parse_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.sim import truth
from torque_calib_ros.tools import cli

PANDA_URDF = ROOT / 'test' / 'data' / 'panda7.urdf'
PANDA_SENSORS = ROOT / 'test' / 'data' / 'panda7_sensors.yaml'
OPEN = 0.04   # m, each finger
ARM_JOINTS = 7


@pytest.fixture(scope='module')
def panda():
    locked_layout = load_layout(PANDA_SENSORS)
    full_layout = dataclasses.replace(locked_layout, locked_joints=())
    full = Robot.from_file(PANDA_URDF, gravity=TILTED_GRAVITY)
    locked = Robot.from_file(PANDA_URDF, gravity=TILTED_GRAVITY,
                             locked_joints=dict(locked_layout.locked_joints))
    rng = np.random.default_rng(7)
    arm = truth.TruthArm(full, full.resolve_sensors(full_layout),
                         [truth.random_sensor(rng) for _ in locked_layout.sensors])
    positions = truth.random_positions(full, 80, rng)
    positions[:, ARM_JOINTS:] = OPEN
    samples = truth.calibration_samples(arm, positions, TWO_POINT_LOADS, rng)
    arm_only = dataclasses.replace(samples, positions=samples.positions[:, :ARM_JOINTS])
    return {'full': (full, full_layout, fit_calibration(full, full_layout, samples)),
            'locked': (locked, locked_layout, fit_calibration(locked, locked_layout, arm_only)),
            'full_urdf': fit_calibration(full, full_layout, samples, link_inertia='urdf'),
            'locked_urdf': fit_calibration(locked, locked_layout, arm_only,
                                           link_inertia='urdf'),
            'arm': arm, 'rng': rng, 'samples': samples}


def test_locked_fingers_leave_the_joint_list(panda):
    locked = panda['locked'][0]
    assert locked.joint_names == [f'panda_joint{k}' for k in range(1, 8)]
    assert len(panda['full'][0].joint_names) == 9


def test_locked_calibration_matches_the_full_data(panda):
    full, locked = panda['full_urdf'], panda['locked_urdf']
    assert sum(s.identifiable for s in locked.sensors) == 7
    for a, b in zip(full.sensors, locked.sensors):
        np.testing.assert_allclose(b.compliance, a.compliance, rtol=1e-9,
                                   atol=1e-12 * np.abs(a.compliance).max())
        assert b.bias == pytest.approx(a.bias, rel=1e-9, abs=1e-9)
    full, locked = panda['full'][2], panda['locked'][2]
    assert locked.link_inertia.source == full.link_inertia.source == 'identified'
    assert sum(s.identifiable for s in locked.sensors) == 7
    for a, b in zip(full.sensors, locked.sensors):
        assert b.frame.gamma == pytest.approx(a.frame.gamma, rel=1e-3)
    assert locked.locked_joints == {'panda_finger_joint1': OPEN, 'panda_finger_joint2': OPEN}


@pytest.mark.parametrize('inertia', ['identified', 'urdf'])
def test_locked_estimates_match_the_full_data(panda, tmp_path, inertia):
    full_robot = panda['full'][0]
    full = panda['full'][2] if inertia == 'identified' else panda['full_urdf']
    locked = panda['locked'][2] if inertia == 'identified' else panda['locked_urdf']
    path = tmp_path / 'locked.yaml'
    write_calibration(path, locked)
    back = read_calibration(path)
    assert back.locked_joints == locked.locked_joints
    # The estimator rebuilds the locked robot from the file alone.
    locked_robot = Robot.from_file(PANDA_URDF, gravity=back.gravity,
                                   locked_joints=back.locked_joints)
    est_full = WrenchEstimator(full_robot, full, model='compliance', frame='ee')
    est_locked = WrenchEstimator(locked_robot, back, model='compliance', frame='ee')
    rng = panda['rng']
    positions = truth.random_positions(full_robot, 50, rng)
    positions[:, ARM_JOINTS:] = OPEN
    wrenches = truth.random_wrenches(50, rng, max_force=5.0)
    errors = {'full': [], 'locked': []}
    for q, w in zip(positions, wrenches):
        z = panda['arm'].readings(q, wrench_ee=w, rng=rng)
        a = est_full.estimate(q, z).wrench
        b = est_locked.estimate(q[:ARM_JOINTS], z).wrench
        if inertia == 'urdf':
            np.testing.assert_allclose(b, a, atol=1e-6)
        errors['full'].append(a[:3] - w[:3])
        errors['locked'].append(b[:3] - w[:3])
    rms = {k: float(np.sqrt(np.mean(np.square(e)))) for k, e in errors.items()}
    assert rms['locked'] < 0.1   # N, pushes of 0-5 N
    assert rms['locked'] == pytest.approx(rms['full'], rel=0.1)


def test_cli_fits_the_data_without_finger_columns(panda, tmp_path):
    robot, layout, _ = panda['locked']
    samples = panda['samples']
    csv = tmp_path / 'arm_only.csv'
    write_samples(csv, dataclasses.replace(samples, positions=samples.positions[:, :7]),
                  robot.joint_names, layout.names)
    out = tmp_path / 'cal.yaml'
    gravity = ','.join(repr(float(g)) for g in TILTED_GRAVITY)
    code = cli.main(['fit', '--urdf', str(PANDA_URDF), '--sensors', str(PANDA_SENSORS),
                     '--samples', str(csv), '--out', str(out), '--gravity', gravity])
    assert code == 0
    assert read_calibration(out).locked_joints['panda_finger_joint1'] == OPEN


def test_a_joint_neither_in_the_data_nor_locked_is_named(panda, tmp_path, capsys):
    robot, layout, _ = panda['locked']
    samples = panda['samples']
    csv = tmp_path / 'arm_only.csv'
    write_samples(csv, dataclasses.replace(samples, positions=samples.positions[:, :7]),
                  robot.joint_names, layout.names)
    with pytest.raises(InputError, match='missing columns q:panda_finger_joint1, '
                       'q:panda_finger_joint2 .*locked_joints'):
        read_samples(csv, panda['full'][0].joint_names, layout.names)


@pytest.mark.parametrize('locked, message', [
    ({'panda_thumb': 0.0}, "unknown joint 'panda_thumb'"),
    ({'panda_finger_joint1': 0.5}, 'panda_finger_joint1 at 0.5 is outside its limits'),
])
def test_bad_locks_are_named(locked, message):
    with pytest.raises(InputError, match=message):
        Robot.from_file(PANDA_URDF, locked_joints=locked)


def test_a_locked_sensor_joint_is_refused():
    layout = parse_layout({'ee_frame': 'panda_hand_tcp', 'locked_joints': {'panda_joint7': 0.0},
                           'sensors': [{'name': 't7', 'joint': 'panda_joint7'}]}, 'test')
    robot = Robot.from_file(PANDA_URDF, locked_joints=dict(layout.locked_joints))
    with pytest.raises(InputError, match="joint 'panda_joint7' is locked"):
        robot.resolve_sensors(layout)


@pytest.mark.parametrize('value, message', [
    ([0.04], 'locked_joints must map joint names to positions'),
    ({'panda_finger_joint1': 'open'}, 'panda_finger_joint1 must be a finite position'),
    ({'panda_finger_joint1': float('nan')}, 'panda_finger_joint1 must be a finite position'),
])
def test_malformed_locks_are_refused(value, message):
    with pytest.raises(InputError, match=message):
        parse_layout({'ee_frame': 'panda_hand_tcp', 'locked_joints': value,
                      'sensors': [{'name': 't1', 'joint': 'panda_joint1'}]}, 'test')
