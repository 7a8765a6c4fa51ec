"""
URDF -> Pinocchio model, sensor frames, and the theoretical loads L_i (eqs. 3-6).

Conventions: base = the URDF root link (Pinocchio's world). A wrench vector is [f; m]
(N, N m). The load L_i on sensor i is what the distal side exerts on the sensor, in its
nominal frame, moment about the frame origin. An external wrench F at the end effector is
given in base axes with its moment about the end-effector origin p_E.
"""
from dataclasses import dataclass, field
import hashlib

import numpy as np
import pinocchio as pin

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.layout import SensorLayout, SensorSpec

STANDARD_GRAVITY = (0.0, 0.0, -9.80665)
# Joint positions this far beyond the URDF limits are a broken message, not overtravel.
LIMIT_MARGIN = 0.2   # rad or m
_AXIS_TOL = 1e-9


def _zero3():
    return np.zeros(3)


def cross_rows(a, b):
    """Row-wise a x b for (n, 3) arrays (np.cross is slow on small arrays)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def rotate_rows(rotation, vectors):
    """(n, 3, 3) @ (n, 3) row by row."""
    return (rotation @ vectors[..., None])[..., 0]


def skew_stack(v):
    """(n, 3) -> (n, 3, 3) cross-product matrices."""
    s = np.zeros((len(v), 3, 3))
    s[:, 0, 1], s[:, 0, 2], s[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    s[:, 1, 0], s[:, 2, 0], s[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return s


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


def model_fingerprint(model):
    """
    SHA-256 of what the calculation depends on: joints, placements, axes, inertias, frames.

    Parsed values rather than URDF bytes, so comments, formatting and xacro timestamps do
    not change it while a changed length, axis or mass does.
    """
    def text(values):
        # Fixed point, -0 folded into 0: last-bit noise such as cos(pi/2) must not count.
        return ' '.join(f'{v:.9f}' for v in np.round(np.ravel(values), 9) + 0.0)

    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    parts = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        inertia = model.inertias[j]
        parts += [f'J {model.names[j]} {joint.shortname()} {model.parents[j]}',
                  text(model.jointPlacements[j].homogeneous), text(data.joints[j].S),
                  text([inertia.mass]), text(inertia.lever), text(inertia.inertia)]
    for frame in model.frames:
        parts += [f'F {frame.name} {frame.parentJoint}', text(frame.placement.homogeneous)]
    return hashlib.sha256('\n'.join(parts).encode()).hexdigest()


def lock_joints(model, locked):
    """
    Pinocchio's reduced model with the joints in `locked` ({name: position}) fixed there.

    Their bodies merge into their parents', as fixed joints do; what is not locked keeps
    its place and order.
    """
    if not locked:
        return model
    names = [model.names[j] for j in range(1, model.njoints)]
    q = pin.neutral(model)
    ids = []
    for name, position in locked.items():
        jid = model.getJointId(name)
        if jid >= model.njoints:
            raise InputError(f'locked_joints: unknown joint {name!r} (the URDF has '
                             f'{", ".join(names)})')
        joint = model.joints[jid]
        if joint.nq == 2:
            q[joint.idx_q:joint.idx_q + 2] = np.cos(position), np.sin(position)
        else:
            low, high = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[
                joint.idx_q]
            if not low - 1e-9 <= position <= high + 1e-9:
                raise InputError(f'locked_joints: {name} at {position:g} is outside its '
                                 f'limits [{low:g}, {high:g}]')
            q[joint.idx_q] = position
        ids.append(jid)
    return pin.buildReducedModel(model, ids, q)


class Robot:
    """
    A serial or tree robot with revolute/prismatic joints, from URDF text.

    locked_joints ({name: position}) are fixed at that position (core.robot.lock_joints):
    they leave joint_names, so data need not carry them.
    """

    def __init__(self, urdf_xml, gravity=STANDARD_GRAVITY, locked_joints=None):
        if not isinstance(urdf_xml, str) or '<robot' not in urdf_xml:
            raise InputError('robot description is not URDF (no <robot> element)')
        try:
            model = pin.buildModelFromXML(urdf_xml)
        except (RuntimeError, ValueError) as e:
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise InputError(f'URDF cannot be parsed: {first}') from None
        self.locked_joints = dict(locked_joints or {})
        self.model = lock_joints(model, self.locked_joints)
        self.gravity = np.asarray(gravity, dtype=float).reshape(3)
        if not np.all(np.isfinite(self.gravity)):
            raise InputError(f'gravity must be finite, got {list(gravity)}')
        self.model.gravity = pin.Motion(self.gravity, np.zeros(3))
        self.joint_names = []
        for j in range(1, self.model.njoints):
            joint = self.model.joints[j]
            if joint.nv != 1 or joint.nq not in (1, 2):
                raise InputError(f'joint {self.model.names[j]!r} is a {joint.shortname()}: '
                                 'only revolute, continuous and prismatic joints are supported')
            self.joint_names.append(self.model.names[j])
        roots = [f.name for f in self.model.frames
                 if f.type == pin.FrameType.BODY and f.parentJoint == 0]
        self.base_frame = roots[0] if roots else 'universe'
        self.fingerprint = model_fingerprint(self.model)
        self._neutral = pin.neutral(self.model)
        self._limits = self.position_limits()
        joints = [self.model.joints[j] for j in range(1, self.model.njoints)]
        self._single = np.array([k for k, j in enumerate(joints) if j.nq == 1], dtype=int)
        self._index_q = np.array([joints[k].idx_q for k in self._single], dtype=int)
        self._unbounded = np.array([k for k, j in enumerate(joints) if j.nq == 2], dtype=int)
        self._index_cos = np.array([joints[k].idx_q for k in self._unbounded], dtype=int)

    @classmethod
    def from_file(cls, path, gravity=STANDARD_GRAVITY, locked_joints=None):
        try:
            with open(path, 'r', encoding='utf-8') as f:
                text = f.read()
        except OSError as e:
            raise InputError(f'cannot read URDF {path}: {e.strerror}') from None
        except UnicodeDecodeError:
            raise InputError(f'URDF {path} is not UTF-8 text') from None
        return cls(text, gravity, locked_joints)

    def position_limits(self):
        """(lower, upper) per joint, widened by LIMIT_MARGIN; +-inf for continuous joints."""
        lower, upper = [], []
        for j in range(1, self.model.njoints):
            joint = self.model.joints[j]
            bounded = joint.nq == 1
            lower.append(self.model.lowerPositionLimit[joint.idx_q] - LIMIT_MARGIN
                         if bounded else -np.inf)
            upper.append(self.model.upperPositionLimit[joint.idx_q] + LIMIT_MARGIN
                         if bounded else np.inf)
        return np.array(lower), np.array(upper)

    def check_positions(self, positions):
        """Raise InputError naming the first joint far outside its limits."""
        lower, upper = self._limits
        outside = np.flatnonzero((positions < lower) | (positions > upper))
        if outside.size:
            k = outside[0]
            raise InputError(f'joint {self.joint_names[k]} at {positions[k]:.6g} is outside its '
                             f'limits [{lower[k] + LIMIT_MARGIN:.6g}, '
                             f'{upper[k] - LIMIT_MARGIN:.6g}]')

    def configuration(self, positions):
        """Joint positions (rad or m, in joint_names order) -> Pinocchio configuration."""
        positions = np.asarray(positions, dtype=float)
        q = self._neutral.copy()
        q[self._index_q] = positions[self._single]
        q[self._index_cos] = np.cos(positions[self._unbounded])
        q[self._index_cos + 1] = np.sin(positions[self._unbounded])
        return q

    def _joint_id(self, name, sensor):
        jid = self.model.getJointId(name)
        if name in self.locked_joints:
            raise InputError(f'sensor {sensor!r}: joint {name!r} is locked (locked_joints): '
                             'a locked joint carries no sensor')
        if jid >= self.model.njoints:
            raise InputError(f'sensor {sensor!r}: unknown joint {name!r} '
                             f'(the URDF has {", ".join(self.joint_names)})')
        return jid

    def _body_frame_id(self, link, sensor):
        fid = self.model.getFrameId(link, pin.FrameType.BODY)
        if fid >= self.model.nframes:
            raise InputError(f'sensor {sensor!r}: unknown link {link!r}')
        if self.model.frames[fid].parentJoint == 0:
            raise InputError(f'sensor {sensor!r}: link {link!r} does not move with any joint, '
                             'so it carries no joint-distal load')
        return fid

    def resolve_sensor(self, spec):
        """Joint sensor -> explicit nominal frame in the joint's child link; checks names."""
        if spec.joint is None or spec.link is not None:
            self._body_frame_id(spec.link, spec.name)
            if spec.joint is not None:
                self._joint_id(spec.joint, spec.name)
            return spec
        jid = self._joint_id(spec.joint, spec.name)
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, pin.neutral(self.model))
        motion = np.asarray(data.joints[jid].S).reshape(6)
        if np.linalg.norm(motion[3:]) < 0.5:
            raise InputError(f'sensor {spec.name!r}: joint {spec.joint!r} is not revolute; '
                             'a torque sensor needs a rotation axis')
        axis = motion[3:] / np.linalg.norm(motion[3:])
        child = [f for f in self.model.frames
                 if f.type == pin.FrameType.BODY and f.parentJoint == jid
                 and np.allclose(f.placement.homogeneous, np.eye(4))]
        if not child:
            raise InputError(f'sensor {spec.name!r}: joint {spec.joint!r} has no child link')
        rpy = pin.rpy.matrixToRpy(rotation_z_to(axis))
        return SensorSpec(name=spec.name, link=child[0].name, xyz=(0.0, 0.0, 0.0),
                          rpy=tuple(float(a) for a in rpy), joint=spec.joint)

    def resolve_sensors(self, layout):
        return SensorLayout(ee_frame=layout.ee_frame,
                            sensors=tuple(self.resolve_sensor(s) for s in layout.sensors))


@dataclass
class Kinematics:
    """Everything one configuration (and, moving, its velocity and acceleration) gives."""

    sensor_rotation: np.ndarray   # (n, 3, 3) base <- nominal frame i
    sensor_position: np.ndarray   # (n, 3) nominal origin in base [m]
    ee_rotation: np.ndarray       # (3, 3) base <- ee frame
    ee_position: np.ndarray       # (3,)
    link_world: np.ndarray        # (n, 6) links' own load on each sensor (weight, and when
    #                               moving their inertial loads): base axes, moment about the
    #                               sensor origin (zeros when off)
    # The ee's motion in base axes, zero when still: angular velocity [rad/s], angular
    # acceleration [rad/s^2], acceleration of its origin without gravity [m/s^2].
    ee_angular_velocity: np.ndarray = field(default_factory=_zero3)
    ee_angular_acceleration: np.ndarray = field(default_factory=_zero3)
    ee_acceleration: np.ndarray = field(default_factory=_zero3)

    @property
    def link_load(self):
        """Give the links' own load on each sensor in its nominal frame: part of L_i."""
        rt = np.transpose(self.sensor_rotation, (0, 2, 1))
        return np.concatenate([rotate_rows(rt, self.link_world[:, :3]),
                               rotate_rows(rt, self.link_world[:, 3:])], axis=1)

    def wrench_maps(self):
        """X_i with L_i = X_i F for F at the ee (base axes, moment about p_E): eqs. 3-6."""
        n = len(self.sensor_position)
        rt = np.transpose(self.sensor_rotation, (0, 2, 1))
        lever = self.ee_position[None, :] - self.sensor_position
        x = np.zeros((n, 6, 6))
        x[:, :3, :3] = rt
        x[:, 3:, 3:] = rt
        x[:, 3:, :3] = rt @ skew_stack(lever)
        return x

    def point_mass_wrench(self, mass, com_ee, gravity):
        """
        Wrench at the ee (base axes, about p_E) of a point mass at com_ee (ee frame).

        Its weight, less its inertial force m a when the arm moves (a point mass has no
        rotational inertia): a = a_E + alpha x r + omega x (omega x r).
        """
        arm = self.ee_rotation @ np.asarray(com_ee, dtype=float)
        w = self.ee_angular_velocity
        accel = (self.ee_acceleration + cross_rows(self.ee_angular_acceleration, arm)
                 + cross_rows(w, cross_rows(w, arm)))
        force = mass * (np.asarray(gravity, dtype=float) - accel)
        return np.concatenate([force, cross_rows(arm, force)])

    def ee_from_base(self, wrench):
        """Express the same wrench (same reference point) in ee axes."""
        rt = self.ee_rotation.T
        return np.concatenate([rt @ wrench[:3], rt @ wrench[3:]])

    def base_from_ee(self, wrench):
        r = self.ee_rotation
        return np.concatenate([r @ wrench[:3], r @ wrench[3:]])


def with_link_inertials(model, links):
    """
    Copy of a Pinocchio model with identified masses and CoMs (rotational inertia kept).

    `links`: objects with .joint (the joint whose body it is), .mass and .com (link frame).
    """
    model = pin.Model(model)
    for link in links:
        jid = model.getJointId(link.joint)
        if jid >= model.njoints:
            raise InputError(f'link_inertials: unknown joint {link.joint!r}')
        model.inertias[jid] = pin.Inertia(float(link.mass), np.asarray(link.com, dtype=float),
                                          model.inertias[jid].inertia)
    return model


class LoadModel:
    """
    Sensor frames on a robot and the loads they carry.

    A sensor on link k carries everything distal to joint k, all of link k included, plus
    the external load. The links' own load is what joint k's subtree exerts through it by
    the full rigid-body dynamics (Pinocchio's RNEA): its weight when still, plus its
    inertial and Coriolis loads when the arm moves. `link_inertials` (identified masses and
    CoMs, core.link_inertia) replace the URDF's for those links.
    """

    def __init__(self, robot, layout, link_gravity=True, link_inertials=None):
        self.robot = robot
        self.layout = robot.resolve_sensors(layout)
        self.link_gravity = link_gravity
        self.model = with_link_inertials(robot.model, link_inertials or [])
        model = self.model
        ee = layout.ee_frame
        if not model.existFrame(ee):
            raise InputError(f'unknown ee_frame {ee!r} (not a link or frame of the URDF)')
        self.ee_frame_id = model.getFrameId(ee)
        ee_frame = model.frames[self.ee_frame_id]
        support = set(model.supports[ee_frame.parentJoint])
        self.sensor_joint = []
        self.sensor_placement = []   # nominal frame in its parent joint frame
        for spec in self.layout.sensors:
            body = model.frames[model.getFrameId(spec.link, pin.FrameType.BODY)]
            if body.parentJoint not in support:
                raise InputError(f'sensor {spec.name!r} on link {spec.link!r} is not between the '
                                 f'base and ee_frame {ee!r}: it does not carry the tool load')
            local = pin.SE3(pin.rpy.rpyToMatrix(*spec.rpy), np.asarray(spec.xyz, dtype=float))
            self.sensor_joint.append(body.parentJoint)
            self.sensor_placement.append(body.placement * local)
        self.data = model.createData()
        # Joint placements are read once per call for the joints that matter (Python access
        # to Pinocchio's containers dominates the cost), then everything is vectorised.
        self._joints = sorted(set(self.sensor_joint) | {ee_frame.parentJoint})
        slot = {j: k for k, j in enumerate(self._joints)}
        self._sensor_slot = np.array([slot[j] for j in self.sensor_joint])
        self._ee_slot = slot[ee_frame.parentJoint]
        self._ee_joint = ee_frame.parentJoint
        self._sensor_local = np.stack([p.homogeneous for p in self.sensor_placement])
        self._ee_local = ee_frame.placement.homogeneous
        self._still = np.zeros(model.nv)

    @property
    def sensor_names(self):
        return self.layout.names

    @property
    def has_inertia(self):
        """Whether any link carries mass: without it 'full' dynamics would model nothing."""
        return any(self.model.inertias[j].mass > 0 for j in range(1, self.model.njoints))

    def evaluate(self, q, v=None, a=None):
        """
        Kinematics and the links' own loads at configuration q.

        v and a (joint velocities and accelerations, joint_names order) add the links'
        inertial and Coriolis loads and the ee's motion; None means still. The static load
        is the same RNEA call with both zero.
        """
        model, data = self.model, self.data
        moving = v is not None or a is not None
        v = self._still if v is None else np.asarray(v, dtype=float)
        a = self._still if a is None else np.asarray(a, dtype=float)
        # RNEA fills the local placements, velocities, accelerations (with gravity as a base
        # acceleration, a_gf) and the forces each joint transmits; not the world placements.
        pin.rnea(model, data, q, v, a)
        pin.updateGlobalPlacements(model, data)
        joint_pose = np.array([data.oMi[j].homogeneous for j in self._joints])
        sensor = joint_pose[self._sensor_slot] @ self._sensor_local
        ee = joint_pose[self._ee_slot] @ self._ee_local
        rot, pos = sensor[:, :3, :3], sensor[:, :3, 3]
        if self.link_gravity:
            # data.f[j]: what joint j transmits to its subtree (joint frame, moment about the
            # joint origin); the subtree exerts the opposite on the sensor.
            local = -np.array([data.f[j].vector for j in self._joints])[self._sensor_slot]
            joint = joint_pose[self._sensor_slot]
            force = rotate_rows(joint[:, :3, :3], local[:, :3])
            moment = (rotate_rows(joint[:, :3, :3], local[:, 3:])
                      + cross_rows(joint[:, :3, 3] - pos, force))
            link = np.concatenate([force, moment], axis=1)
        else:
            link = np.zeros((len(pos), 6))
        if not moving:
            return Kinematics(rot, pos, ee[:3, :3], ee[:3, 3], link)
        return Kinematics(rot, pos, ee[:3, :3], ee[:3, 3], link, *self._ee_motion(ee))

    def _ee_motion(self, ee):
        """Return the ee's angular velocity and acceleration and its origin's acceleration."""
        data = self.data
        joint_rotation = data.oMi[self._ee_joint].rotation
        velocity, spatial = data.v[self._ee_joint], data.a_gf[self._ee_joint]
        w, v_origin = velocity.angular, velocity.linear
        alpha = spatial.angular
        # a_gf carries -g as a base acceleration: take it out of the linear part.
        linear = spatial.linear + joint_rotation.T @ self.robot.gravity
        arm = self._ee_local[:3, 3]
        accel = (linear + cross_rows(w, v_origin) + cross_rows(alpha, arm)
                 + cross_rows(w, cross_rows(w, arm)))
        return joint_rotation @ w, joint_rotation @ alpha, joint_rotation @ accel

    def theoretical_loads(self, q, mass, com_ee):
        """L_i (n, 6) under a point weight `mass` at `com_ee` plus the links' own weight."""
        kin = self.evaluate(q)
        wrench = kin.point_mass_wrench(mass, com_ee, self.robot.gravity)
        return kin.wrench_maps() @ wrench + kin.link_load
