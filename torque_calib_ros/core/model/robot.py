"""
URDF -> Pinocchio model, sensor frames, and the theoretical loads L_i (eqs. 3-6).

Conventions: base = the URDF root link (Pinocchio's world). A wrench vector is [f; m]
(N, N m). The load L_i on sensor i is what the distal side exerts on the sensor, in its
nominal frame, moment about the frame origin. An external wrench F at the end effector is
given in base axes with its moment about the end-effector origin p_E.
"""
from functools import cached_property
import hashlib

import numpy as np
import pinocchio as pin

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.sensor_frames import child_link, resolve_sensor, resolve_sensors

STANDARD_GRAVITY = (0.0, 0.0, -9.80665)
# Joint positions this far beyond the URDF limits are a broken message, not overtravel.
LIMIT_MARGIN = 0.2   # rad or m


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
    """(..., 3, 3) times (..., 3), written out: numpy's matmul is slow on 3 x 3 stacks."""
    return (rotation[..., 0] * vectors[..., 0, None] + rotation[..., 1] * vectors[..., 1, None]
            + rotation[..., 2] * vectors[..., 2, None])


def point_mass_wrench(mass, com_ee, gravity, ee_rotation, motion):
    """
    Wrench at the ee (base axes, about p_E) of a point mass at com_ee (ee frame).

    Its weight, less its inertial force m a when the arm moves (a point mass has no
    rotational inertia): a = a_E + alpha x r + omega x (omega x r). motion (..., 3, 3): the
    ee's angular velocity, angular acceleration and acceleration (base axes) as rows; one
    sample or N (a leading axis on mass, ee_rotation and motion; com_ee (3,) or (N, 3)).
    """
    w, alpha, accel = motion[..., 0, :], motion[..., 1, :], motion[..., 2, :]
    arm = rotate_rows(ee_rotation, np.broadcast_to(np.asarray(com_ee, dtype=float),
                                                   accel.shape))
    accel = accel + cross_rows(alpha, arm) + cross_rows(w, cross_rows(w, arm))
    force = np.asarray(mass, dtype=float)[..., None] * (np.asarray(gravity) - accel)
    return np.concatenate([force, cross_rows(arm, force)], axis=-1)


def skew_stack(v):
    """(n, 3) -> (n, 3, 3) cross-product matrices."""
    s = np.zeros((len(v), 3, 3))
    s[:, 0, 1], s[:, 0, 2], s[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    s[:, 1, 0], s[:, 2, 0], s[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return s


def body_name(model, jid):
    """Name a joint's body for a user: the link it moves, else the joint's own name."""
    return child_link(model, jid) or model.names[jid]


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

    locked_joints ({name: position}) are fixed at that position (core.model.robot.lock_joints):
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
        # Without continuous joints the configuration is the positions themselves.
        self._plain = (not len(self._unbounded)
                       and np.array_equal(self._index_q, np.arange(self.model.nq)))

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

    def keep_outs(self, ranges):
        """
        Check a user's keep-out ranges {joint: (lo, hi)} [rad or m]: -> {joint index: (lo, hi)}.

        Each must name a joint and lie within its URDF limits (InputError says which not).
        """
        lower, upper = (v + s * LIMIT_MARGIN for v, s in zip(self.position_limits(), (1, -1)))
        out = {}
        for name, (lo, hi) in (ranges or {}).items():
            if name not in self.joint_names:
                raise InputError(f'--limits: unknown joint {name!r} '
                                 f'(the URDF has {", ".join(self.joint_names)})')
            k = self.joint_names.index(name)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise InputError(f'--limits {name}: need lo < hi, got {lo:g},{hi:g}')
            if lo < lower[k] - 1e-9 or hi > upper[k] + 1e-9:
                raise InputError(f'--limits {name}={lo:g},{hi:g} reaches outside its URDF '
                                 f'limits [{lower[k]:g}, {upper[k]:g}]')
            out[k] = (lo, hi)
        return out

    def speed_limits(self, default):
        """Return the URDF's velocity limit per joint [rad/s or m/s]; `default` where none."""
        limits = np.array([self.model.velocityLimit[self.model.joints[j].idx_v]
                           for j in range(1, self.model.njoints)], dtype=float)
        return np.where(np.isfinite(limits) & (limits > 0.0), limits, default)

    def continuous_joints(self):
        """Bool per joint: continuous (unbounded revolute, its position wraps at +-pi)."""
        return np.array([self.model.joints[j].nq == 2 for j in range(1, self.model.njoints)])

    def check_positions(self, positions):
        """Raise InputError naming the first joint far outside its limits."""
        lower, upper = self._limits
        if ((positions >= lower) & (positions <= upper)).all():
            return
        outside = np.flatnonzero((positions < lower) | (positions > upper))
        if outside.size:
            k = outside[0]
            raise InputError(f'joint {self.joint_names[k]} at {positions[k]:.6g} is outside its '
                             f'limits [{lower[k] + LIMIT_MARGIN:.6g}, '
                             f'{upper[k] - LIMIT_MARGIN:.6g}]')

    def configuration(self, positions):
        """Joint positions (rad or m, in joint_names order) -> Pinocchio configuration."""
        if self._plain:
            return np.array(positions, dtype=float)
        positions = np.asarray(positions, dtype=float)
        q = self._neutral.copy()
        q[self._index_q] = positions[self._single]
        q[self._index_cos] = np.cos(positions[self._unbounded])
        q[self._index_cos + 1] = np.sin(positions[self._unbounded])
        return q

    def resolve_sensor(self, spec):
        """Joint sensor -> explicit nominal frame in the joint's child link (sensor_frames)."""
        return resolve_sensor(self, spec)

    def resolve_sensors(self, layout):
        """Return the layout with every sensor resolved (resolve_sensor)."""
        return resolve_sensors(self, layout)


class Kinematics:
    """
    Everything one configuration (and, moving, its velocity and acceleration) gives.

    Read from Pinocchio as whole arrays of the probe model (see probe_model): its world
    Jacobian, the ee Jacobian and the probe wrenches, plus the ee pose. The estimator's step
    uses the ee Jacobian and the wrenches; the per-sensor frames and loads are derived on
    first use.
    """

    def __init__(self, loads, jacobian, ee_jacobian, wrenches, ee_pose, motion=None):
        self._loads = loads
        self._jacobian = jacobian        # (6, nv) world frame, of the probe model
        self.ee_jacobian = ee_jacobian   # (6, nv) at the ee origin, base axes (the paper's J')
        self.joint_wrench = wrenches     # (nv,) RNEA torques; at each probe, what it
        #                                  transmits to its subtree (probe frame, [f; m])
        self.ee_rotation = ee_pose[:3, :3]   # base <- ee frame
        self.ee_position = ee_pose[:3, 3]
        # The ee's motion in base axes, zero when still: angular velocity [rad/s], angular
        # acceleration [rad/s^2], acceleration of its origin without gravity [m/s^2].
        self.ee_angular_velocity, self.ee_angular_acceleration, self.ee_acceleration = (
            motion if motion else (_zero3(), _zero3(), _zero3()))

    @cached_property
    def _probe_pose(self):
        """Rotation (k, 3, 3) and origin (k, 3) of each probe in base coordinates."""
        # A free-flyer's world Jacobian columns are its action matrix [[R, [p]R], [0, R]].
        blocks = self._jacobian[:, self._loads.probe_columns].transpose(1, 0, 2)
        rotation = blocks[:, 3:, 3:]
        skew = blocks[:, :3, 3:] @ np.transpose(rotation, (0, 2, 1))
        return rotation, np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=1)

    @cached_property
    def _sensor_pose(self):
        rotation, origin = self._probe_pose
        slot, local = self._loads.sensor_probe, self._loads.sensor_local
        rot = rotation[slot]
        return rot @ local[:, :3, :3], origin[slot] + rotate_rows(rot, local[:, :3, 3])

    @property
    def sensor_rotation(self):
        """(n, 3, 3) base <- nominal frame i."""
        return self._sensor_pose[0]

    @property
    def sensor_position(self):
        """(n, 3) nominal origin in base [m]."""
        return self._sensor_pose[1]

    @cached_property
    def link_world(self):
        """
        Give the links' own load on each sensor (weight, and moving their inertial loads).

        (n, 6), base axes, moment about the sensor origin; zeros without link_gravity.
        """
        rotation, origin = self._probe_pose
        slot = self._loads.sensor_probe
        # The subtree exerts the opposite of what the probe transmits to it.
        local = -self.joint_wrench[self._loads.probe_columns[slot]]
        rot = rotation[slot]
        force = rotate_rows(rot, local[:, :3])
        moment = (rotate_rows(rot, local[:, 3:])
                  + cross_rows(origin[slot] - self.sensor_position, force))
        return np.concatenate([force, moment], axis=1)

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
        """Wrench at the ee (base axes, about p_E) of a point mass at com_ee (ee frame)."""
        return point_mass_wrench(mass, com_ee, gravity, self.ee_rotation, np.stack(
            [self.ee_angular_velocity, self.ee_angular_acceleration, self.ee_acceleration]))

    def ee_from_base(self, wrench):
        """Express the same wrench (same reference point) in ee axes."""
        rt = self.ee_rotation.T
        return np.concatenate([rt @ wrench[:3], rt @ wrench[3:]])

    def base_from_ee(self, wrench):
        r = self.ee_rotation
        return np.concatenate([r @ wrench[:3], r @ wrench[3:]])


def with_link_inertials(model, links):
    """
    Copy of a Pinocchio model with identified inertials in place of the URDF's.

    `links`: objects with .joint (the joint whose body it is) and .inertia_for(urdf inertia)
    -> pinocchio.Inertia (a static fit's masses and CoMs, or a dynamic identification's
    bodies: core/sensor_model).
    """
    model = pin.Model(model)
    for link in links:
        jid = model.getJointId(link.joint)
        if jid >= model.njoints:
            raise InputError(f'link_inertials: unknown joint {link.joint!r}')
        model.inertias[jid] = link.inertia_for(model.inertias[jid])
    return model


def probe_model(model, probed, ee_frame):
    """
    Copy of `model` with a free-flyer "probe" right after each joint in `probed`.

    A probe sits at its joint's frame and carries that joint's body; held at identity with
    zero velocity and acceleration it changes no motion or load. Its RNEA torques are then
    the full wrench the joint transmits to its subtree, and its world Jacobian columns are
    the joint's pose: what would otherwise be read joint by joint from Pinocchio's
    containers, at about a microsecond each from Python. -> (model, {joint: probe joint},
    ee frame id, q index, v index), the indices of the original's entries in the probe
    model's configuration and velocity.
    """
    out = pin.Model()
    out.gravity = model.gravity
    mapped = {0: 0}
    probes = {}
    index_q, index_v = [], []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        jid = out.addJoint(mapped[model.parents[j]], joint, model.jointPlacements[j],
                           model.names[j])
        new = out.joints[jid]
        index_q += range(new.idx_q, new.idx_q + joint.nq)
        index_v += range(new.idx_v, new.idx_v + joint.nv)
        mapped[j] = jid
        if j in probed:
            jid = out.addJoint(jid, pin.JointModelFreeFlyer(), pin.SE3.Identity(),
                               f'{model.names[j]}/probe')
            probes[j] = jid
            mapped[j] = jid
        out.appendBodyToJoint(jid, model.inertias[j], pin.SE3.Identity())
    frame = model.frames[ee_frame]
    ee = out.addFrame(pin.Frame(frame.name, mapped[frame.parentJoint], 0, frame.placement,
                                pin.FrameType.OP_FRAME))
    return out, probes, ee, np.array(index_q, dtype=int), np.array(index_v, dtype=int)


class LoadModel:
    """
    Sensor frames on a robot and the loads they carry.

    A sensor on link k carries everything distal to joint k, all of link k included, plus
    the external load. The links' own load is what joint k's subtree exerts through it by
    the full rigid-body dynamics (Pinocchio's RNEA): its weight when still, plus its
    inertial and Coriolis loads when the arm moves. `link_inertials` (a static fit's masses
    and CoMs, or a dynamic identification's bodies) replace the URDF's for those links.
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
        # One probe per joint that carries a sensor or the ee (see probe_model).
        probed = sorted(set(self.sensor_joint) | {ee_frame.parentJoint})
        # probe_q, probe_v: where the original's configuration and velocity sit in the
        # probe model's (its joint-torque regressor's too: core/identification).
        (self.probe, probes, self._ee, self.probe_q, self.probe_v) = probe_model(
            model, probed, self.ee_frame_id)
        self.data = self.probe.createData()
        slot = {j: k for k, j in enumerate(probed)}
        self.probe_columns = np.array([range(self.probe.joints[probes[j]].idx_v,
                                             self.probe.joints[probes[j]].idx_v + 6)
                                       for j in probed])
        self.sensor_probe = np.array([slot[j] for j in self.sensor_joint])
        self.sensor_local = np.stack([p.homogeneous for p in self.sensor_placement])
        self._q = pin.neutral(self.probe)
        self._v = np.zeros(self.probe.nv)
        self._a = np.zeros(self.probe.nv)
        self._no_load = np.zeros(self.probe.nv)
        self._was_moving = False

    @property
    def sensor_names(self):
        return self.layout.names

    @property
    def has_inertia(self):
        """Whether any link carries mass: without it 'full' dynamics would model nothing."""
        return any(self.model.inertias[j].mass > 0 for j in range(1, self.model.njoints))

    def sensor_rows(self, rows):
        """
        Map per-sensor rows e_i (e_i . L_i, L_i in nominal frame i) onto the probes: W.

        With it, the rows on the ee wrench are kin.ee_jacobian @ W (one per column) and
        the links' own contribution e_i . L_i,links is -kin.joint_wrench @ W: how the
        identification (core/identification/regressor.py) maps Pinocchio's joint-torque
        regressor onto the sensors.
        """
        w = np.zeros((self.probe.nv, len(rows)))
        for i, (row, placement) in enumerate(zip(np.asarray(rows, dtype=float),
                                                 self.sensor_placement)):
            # L_i from the wrench in its joint's frame: the placement's inverse, on forces.
            w[self.probe_columns[self.sensor_probe[i]], i] = (
                placement.inverse().toDualActionMatrix().T @ row)
        return w

    def evaluate(self, q, v=None, a=None):
        """
        Kinematics and the links' own loads at configuration q, by Pinocchio.

        v and a (joint velocities and accelerations, joint_names order) add the links'
        inertial and Coriolis loads and the ee's motion. None means still: the static load
        is the same RNEA call with both zero. The reference of the compiled kernel
        (load_kernel) the estimator runs, and the simulator's model of the arm.
        """
        model, data = self.probe, self.data
        moving = v is not None or a is not None
        self._q[self.probe_q] = q
        if moving:
            self._v[self.probe_v] = 0.0 if v is None else v
            self._a[self.probe_v] = 0.0 if a is None else a
        elif self._was_moving:
            self._v.fill(0.0)
            self._a.fill(0.0)
        self._was_moving = moving
        # RNEA's own forward pass does not fill the world placements: the Jacobian's does.
        pin.computeJointJacobians(model, data, self._q)
        jacobian = data.J.copy()
        ee_jacobian = pin.getFrameJacobian(model, data, self._ee, pin.LOCAL_WORLD_ALIGNED)
        ee_pose = pin.updateFramePlacement(model, data, self._ee).homogeneous
        wrenches = (pin.rnea(model, data, self._q, self._v, self._a).copy()
                    if self.link_gravity else self._no_load)
        motion = None
        if moving:
            # The ee twist [v; w] at its origin, and its classical acceleration [a; alpha]
            # (RNEA keeps only the accelerations with gravity, a_gf).
            pin.forwardKinematics(model, data, self._q, self._v, self._a)
            twist = ee_jacobian.dot(self._v)
            accel = pin.getFrameClassicalAcceleration(model, data, self._ee,
                                                      pin.LOCAL_WORLD_ALIGNED).vector
            motion = twist[3:], accel[3:], accel[:3]
        return Kinematics(self, jacobian, ee_jacobian, wrenches, ee_pose, motion)

    def theoretical_loads(self, q, mass, com_ee):
        """L_i (n, 6) under a point weight `mass` at `com_ee` plus the links' own weight."""
        kin = self.evaluate(q)
        wrench = kin.point_mass_wrench(mass, com_ee, self.robot.gravity)
        return kin.wrench_maps() @ wrench + kin.link_load
