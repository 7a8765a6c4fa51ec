"""
Poses file: the static samples of a calibration session, as `plan` writes them.

    poses: [{q: {<joint>: <rad>, ...}, load_kg: <kg>, load_com: [x, y, z]}, ...]

load_kg 0 is unloaded; load_com is the weight's centre of mass in ee_frame [m]. The poses are
in visiting order, grouped by load. Other top-level keys (the planner's expectations) are
for people and ignored when read.
"""
import datetime
import math

import numpy as np

from torque_calib_ros.core.calibration.pose_planning import PlannedPose
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.atomic import write_atomic
from torque_calib_ros.core.model.layout import load_yaml
import yaml

FORMAT = 'torque_calib_ros/poses'
VERSION = 1
DEG = 180.0 / math.pi
MM = 1e3


def poses_document(plan, robot, load_kg):
    """Build the YAML document of a Plan: its poses and what each sensor should get from them."""
    expected = []
    for o in plan.outlook:
        entry = {'name': o.name, 'identifiable': o.identifiable}
        if o.reason:
            entry['reason'] = o.reason
        if o.note:
            entry['note'] = o.note
        if o.frame_std is not None:
            entry['std'] = {'gamma_percent': round(100 * float(o.frame_std[0]), 4),
                            'axis_deg': round(DEG * float(max(o.frame_std[1:3])), 4),
                            'offset_mm': round(MM * float(max(o.frame_std[3:5])), 4)}
        expected.append(entry)
    return {
        'format': FORMAT, 'version': VERSION,
        'created': datetime.datetime.now(datetime.timezone.utc).replace(
            microsecond=0).isoformat().replace('+00:00', 'Z'),
        'robot': {'urdf_sha256': robot.fingerprint},
        'gravity': [float(g) for g in robot.gravity],
        'noise_torque': float(plan.noise_torque),
        'load_kg': float(load_kg),
        'expected': expected,
        'poses': [{'q': {j: round(float(v), 6) for j, v in zip(plan.joint_names, p.positions)},
                   'load_kg': float(p.load_kg), 'load_com': [float(c) for c in p.load_com]}
                  for p in plan.poses],
    }


def write_poses(path, plan, robot, load_kg):
    text = yaml.safe_dump(poses_document(plan, robot, load_kg), sort_keys=False,
                          default_flow_style=None, width=100)
    write_atomic(path, text)


def _number(value, what):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f'{what} must be a finite number, got {value!r}')
    return float(value)


def parse_poses(doc, robot, where):
    """Validate a poses document against the robot: every joint, within its limits."""
    if not isinstance(doc, dict) or not isinstance(doc.get('poses'), list) or not doc['poses']:
        raise InputError(f'{where}: expected a mapping with a non-empty "poses" list')
    poses = []
    for k, entry in enumerate(doc['poses']):
        at = f'{where}: poses[{k}]'
        if not isinstance(entry, dict) or not isinstance(entry.get('q'), dict):
            raise InputError(f'{at}: needs q: {{<joint>: <rad>, ...}}')
        q = entry['q']
        unknown = [j for j in q if j not in robot.joint_names]
        if unknown:
            raise InputError(f'{at}: unknown joints {", ".join(map(str, unknown))}')
        missing = [j for j in robot.joint_names if j not in q]
        if missing:
            raise InputError(f'{at}: missing joints {", ".join(missing)}')
        positions = np.array([_number(q[j], f'{at}: q {j}') for j in robot.joint_names])
        try:
            robot.check_positions(positions)
        except InputError as e:
            raise InputError(f'{at}: {e}') from None
        mass = _number(entry.get('load_kg', 0.0), f'{at}: load_kg')
        if mass < 0:
            raise InputError(f'{at}: load_kg {mass:g} is negative')
        com = entry.get('load_com', [0.0, 0.0, 0.0])
        if not isinstance(com, list) or len(com) != 3:
            raise InputError(f'{at}: load_com must be [x, y, z] in m, got {com!r}')
        com = tuple(_number(c, f'{at}: load_com') for c in com)
        poses.append(PlannedPose(positions, mass, com))
    return poses


def read_poses(path, robot):
    return parse_poses(load_yaml(path), robot, str(path))
