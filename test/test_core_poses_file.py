"""The poses file: what plan writes reads back; bad entries are one line naming the pose."""
from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest

from torque_calib_ros.core.calibration.pose_planning import plan_poses
from torque_calib_ros.core.calibration.poses_file import parse_poses, read_poses, write_poses
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
import yaml


@pytest.fixture(scope='module')
def robot():
    return Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)


def test_round_trip(robot, tmp_path):
    plan = plan_poses(robot, load_layout(SENSORS), 15, 0.5, [(0.1, 0.0, 0.03)], candidates=60)
    write_poses(tmp_path / 'poses.yaml', plan, robot, 0.5)
    back = read_poses(tmp_path / 'poses.yaml', robot)
    assert len(back) == 15
    for a, b in zip(plan.poses, back):
        assert np.abs(a.positions - b.positions).max() < 1e-6
        assert (a.load_kg, a.load_com) == (b.load_kg, b.load_com)
    doc = yaml.safe_load((tmp_path / 'poses.yaml').read_text())
    assert doc['robot']['urdf_sha256'] == robot.fingerprint
    assert [e['name'] for e in doc['expected']] == load_layout(SENSORS).names


def pose(**change):
    q = dict.fromkeys(Robot.from_file(ARM_URDF).joint_names, 0.1)
    entry = {'q': q, 'load_kg': 0.5, 'load_com': [0.1, 0.0, 0.03]}
    entry.update(change)
    return {'poses': [entry]}


@pytest.mark.parametrize('doc, message', [
    ({'poses': []}, 'non-empty "poses" list'),
    ({'poses': [{'load_kg': 0}]}, r'poses\[0\]: needs q'),
    (pose(q={'elbow_joint': 0.0}), 'missing joints shoulder_pan_joint'),
    (pose(q={**pose()['poses'][0]['q'], 'gripper': 0.0}), 'unknown joints gripper'),
    (pose(q={**pose()['poses'][0]['q'], 'elbow_joint': float('nan')}),
     'q elbow_joint must be a finite number'),
    (pose(q={**pose()['poses'][0]['q'], 'elbow_joint': 5.0}), 'elbow_joint at 5 is outside'),
    (pose(load_kg=-1.0), 'load_kg -1 is negative'),
    (pose(load_kg='heavy'), 'load_kg must be a finite number'),
    (pose(load_com=[0.1, 0.0]), r'load_com must be \[x, y, z\]'),
])
def test_bad_poses_are_one_clear_error(robot, doc, message):
    with pytest.raises(InputError, match=message):
        parse_poses(doc, robot, 'p.yaml')
