"""
Where a sensor sits on the robot: a joint sensor's nominal frame from its joint's axis.

A sensor given by its joint ({name, joint}) is resolved to the link form: the joint's child
link, origin at the joint frame, z along the joint's rotation axis (the smallest rotation
that takes +z there). A sensor given by its link is checked against the URDF. Robot's
resolve_sensor and resolve_sensors call these.
"""
import numpy as np
import pinocchio as pin

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.layout import SensorLayout, SensorSpec

_AXIS_TOL = 1e-9


def rotation_z_to(axis):
    """Return the smallest rotation that takes +z onto the unit vector `axis`."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, axis))
    if c > 1.0 - _AXIS_TOL:
        return np.eye(3)
    if c < -1.0 + _AXIS_TOL:
        return pin.rpy.rpyToMatrix(np.pi, 0.0, 0.0)
    k = np.cross(z, axis)
    k /= np.linalg.norm(k)
    return pin.AngleAxis(float(np.arccos(np.clip(c, -1.0, 1.0))), k).matrix()


def child_link(model, jid):
    """Return the link a joint moves (its body frame at the joint frame), or None."""
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == jid and np.allclose(
                f.placement.homogeneous, np.eye(4)):
            return f.name
    return None


def sensor_joint_id(robot, name, sensor):
    """Return the id of the joint `name` that `sensor` names; InputError if it has none."""
    jid = robot.model.getJointId(name)
    if name in robot.locked_joints:
        raise InputError(f'sensor {sensor!r}: joint {name!r} is locked (locked_joints): '
                         'a locked joint carries no sensor')
    if jid >= robot.model.njoints:
        raise InputError(f'sensor {sensor!r}: unknown joint {name!r} '
                         f'(the URDF has {", ".join(robot.joint_names)})')
    return jid


def sensor_body_frame_id(robot, link, sensor):
    """Return the body frame id of the moving `link` that `sensor` names, or InputError."""
    model = robot.model
    fid = model.getFrameId(link, pin.FrameType.BODY)
    if fid >= model.nframes:
        raise InputError(f'sensor {sensor!r}: unknown link {link!r}')
    if model.frames[fid].parentJoint == 0:
        raise InputError(f'sensor {sensor!r}: link {link!r} does not move with any joint, '
                         'so it carries no joint-distal load')
    return fid


def resolve_sensor(robot, spec):
    """Joint sensor -> explicit nominal frame in the joint's child link; checks names."""
    if spec.joint is None or spec.link is not None:
        sensor_body_frame_id(robot, spec.link, spec.name)
        if spec.joint is not None:
            sensor_joint_id(robot, spec.joint, spec.name)
        return spec
    model = robot.model
    jid = sensor_joint_id(robot, spec.joint, spec.name)
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    motion = np.asarray(data.joints[jid].S).reshape(6)
    if np.linalg.norm(motion[3:]) < 0.5:
        raise InputError(f'sensor {spec.name!r}: joint {spec.joint!r} is not revolute; '
                         'a torque sensor needs a rotation axis')
    axis = motion[3:] / np.linalg.norm(motion[3:])
    child = child_link(model, jid)
    if child is None:
        raise InputError(f'sensor {spec.name!r}: joint {spec.joint!r} has no child link')
    rpy = pin.rpy.matrixToRpy(rotation_z_to(axis))
    return SensorSpec(name=spec.name, link=child, xyz=(0.0, 0.0, 0.0),
                      rpy=tuple(float(a) for a in rpy), joint=spec.joint, sign=spec.sign)


def resolve_sensors(robot, layout):
    """Return `layout` with every sensor resolved (resolve_sensor)."""
    return SensorLayout(ee_frame=layout.ee_frame,
                        sensors=tuple(resolve_sensor(robot, s) for s in layout.sensors))
