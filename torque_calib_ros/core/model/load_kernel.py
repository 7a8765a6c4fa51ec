"""
The kinematics and the links' own loads of one sample: compiled, one definition for all.

The recursive Newton-Euler algorithm on a JointChain (joint_chain.py): a forward pass of
the joints' placements, velocities and accelerations (gravity as a base acceleration, as
Pinocchio's a_gf), a backward pass of the forces each joint transmits; then each sensor's
frame and the load its subtree exerts on it, and the ee's frame and motion. `sample_loads`
writes one sample's; the estimator's 1 kHz step calls `loads_one`, the batch paths
(estimate_many, fit) `loads_many`, a loop over samples of the same function. Spatial
vectors are [linear; angular] as in Pinocchio; test_load_kernel checks `rnea` against
pinocchio.rnea and the loads against LoadModel.evaluate (Pinocchio) to 1e-10.
"""
import numpy as np

from torque_calib_ros.core.compiled import kernel


# 3-vectors are tuples inside the kernels: values on the stack, where a small array would
# be a heap allocation (about 50 ns each, dozens a joint).
@kernel
def _vec(x):
    return (x[0], x[1], x[2])


@kernel
def _put(out, x):
    out[0], out[1], out[2] = x[0], x[1], x[2]


@kernel
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@kernel
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def _scaled(s, a):
    return (s * a[0], s * a[1], s * a[2])


@kernel
def cross(a, b):
    """Return a x b of two 3-vectors (tuples or arrays), as a tuple."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def times(r, v):
    """Return r @ v of a 3 x 3 and a 3-vector."""
    return (r[0, 0] * v[0] + r[0, 1] * v[1] + r[0, 2] * v[2],
            r[1, 0] * v[0] + r[1, 1] * v[1] + r[1, 2] * v[2],
            r[2, 0] * v[0] + r[2, 1] * v[1] + r[2, 2] * v[2])


@kernel
def times_t(r, v):
    """Return r.T @ v."""
    return (r[0, 0] * v[0] + r[1, 0] * v[1] + r[2, 0] * v[2],
            r[0, 1] * v[0] + r[1, 1] * v[1] + r[2, 1] * v[2],
            r[0, 2] * v[0] + r[1, 2] * v[1] + r[2, 2] * v[2])


@kernel
def _product(a, b, out):
    """Write a @ b of 3 x 3 matrices into out."""
    for i in range(3):
        for k in range(3):
            out[i, k] = a[i, 0] * b[0, k] + a[i, 1] * b[1, k] + a[i, 2] * b[2, k]


@kernel
def unpack(floats, ints):
    """Return (tree, frames) of a JointChain's floats and ints (see JointChain)."""
    count, sensors, ee_joint = ints[0], ints[1], ints[2]
    at = 0
    rotation = floats[at:at + 9 * count].reshape((count, 3, 3))
    at += 9 * count
    translation = floats[at:at + 3 * count].reshape((count, 3))
    at += 3 * count
    linear = floats[at:at + 3 * count].reshape((count, 3))
    at += 3 * count
    angular = floats[at:at + 3 * count].reshape((count, 3))
    at += 3 * count
    once = floats[at:at + 9 * count].reshape((count, 3, 3))
    at += 9 * count
    twice = floats[at:at + 9 * count].reshape((count, 3, 3))
    at += 9 * count
    mass = floats[at:at + count]
    at += count
    com = floats[at:at + 3 * count].reshape((count, 3))
    at += 3 * count
    inertia = floats[at:at + 9 * count].reshape((count, 3, 3))
    at += 9 * count
    gravity = floats[at:at + 3]
    at += 3
    local_rot = floats[at:at + 9 * sensors].reshape((sensors, 3, 3))
    at += 9 * sensors
    local_pos = floats[at:at + 3 * sensors].reshape((sensors, 3))
    at += 3 * sensors
    ee_rot = floats[at:at + 9].reshape((3, 3))
    ee_pos = floats[at + 9:at + 12]
    parent = ints[3:3 + count]
    revolute = ints[3 + count:3 + 2 * count] != 0
    sensor_joint = ints[3 + 2 * count:3 + 2 * count + sensors]
    return ((parent, revolute, rotation, translation, linear, angular, once, twice, mass, com,
             inertia, gravity), (sensor_joint, local_rot, local_pos, ee_joint, ee_rot, ee_pos))


@kernel
def _inertia_times(mass, com, inertia, linear, angular):
    """Spatial momentum (force, torque) of a body's inertia for the motion (linear, angular)."""
    force = _scaled(mass, _sub(linear, cross(com, angular)))
    return force, _add(times(inertia, angular), cross(com, force))


@kernel
def rnea(tree, q, v, a, moving, rot, pos, vel, acc, force, local_rot, local_pos):
    """
    RNEA of one sample: every joint's world placement, v, a_gf and transmitted force f.

    q, v, a (joints,); moving False: still (v and a not read, the weight alone). Writes by
    joint id: rot (J, 3, 3), pos (J, 3) as Pinocchio's oMi, vel, acc (J, 6) as its v and
    a_gf (-g at the base), force (J, 6) as its f, each in the joint's frame; local_rot,
    local_pos: each joint's placement in its parent.
    """
    (parent, revolute, rotation, translation, linear, angular, once, twice, mass, com,
     inertia, gravity) = tree
    rot[0] = np.eye(3)
    pos[0] = 0.0
    vel[0] = 0.0
    acc[0, :3] = -gravity
    acc[0, 3:] = 0.0
    for j in range(1, len(parent)):
        k, up, r = j - 1, parent[j], local_rot[j]
        if revolute[j]:
            s, c = np.sin(q[k]), 1.0 - np.cos(q[k])
            for i in range(3):
                for m in range(3):
                    r[i, m] = rotation[j, i, m] + s * once[j, i, m] + c * twice[j, i, m]
            p = _vec(translation[j])
        else:
            r[:] = rotation[j]
            p = _add(_vec(translation[j]), times(rotation[j], _scaled(q[k], _vec(linear[j]))))
        _put(local_pos[j], p)
        _product(rot[up], r, rot[j])
        _put(pos[j], _add(_vec(pos[up]), times(rot[up], p)))
        body = (mass[j], _vec(com[j]), inertia[j])
        # The parent's motion seen from this joint's frame: M^-1 . (linear, angular).
        up_ang = _vec(acc[up, 3:])
        a_lin = times_t(r, _sub(_vec(acc[up, :3]), cross(p, up_ang)))
        a_ang = times_t(r, up_ang)
        if moving:
            sv_lin, sv_ang = _scaled(v[k], _vec(linear[j])), _scaled(v[k], _vec(angular[j]))
            up_w = _vec(vel[up, 3:])
            lin = _add(times_t(r, _sub(_vec(vel[up, :3]), cross(p, up_w))), sv_lin)
            ang = _add(times_t(r, up_w), sv_ang)
            _put(vel[j, :3], lin)
            _put(vel[j, 3:], ang)
            # + S qdd + v x (S qd)
            a_lin = _add(_add(a_lin, _scaled(a[k], _vec(linear[j]))),
                         _add(cross(ang, sv_lin), cross(lin, sv_ang)))
            a_ang = _add(_add(a_ang, _scaled(a[k], _vec(angular[j]))), cross(ang, sv_ang))
            f, n = _inertia_times(*body, a_lin, a_ang)
            # f = I a + v x* (I v)
            h_lin, h_ang = _inertia_times(*body, lin, ang)
            f = _add(f, cross(ang, h_lin))
            n = _add(n, _add(cross(ang, h_ang), cross(lin, h_lin)))
        else:
            vel[j] = 0.0
            f, n = _inertia_times(*body, a_lin, a_ang)
        _put(acc[j, :3], a_lin)
        _put(acc[j, 3:], a_ang)
        _put(force[j, :3], f)
        _put(force[j, 3:], n)
    for j in range(len(parent) - 1, 0, -1):
        up = parent[j]
        if up:
            f = times(local_rot[j], _vec(force[j, :3]))
            n = _add(times(local_rot[j], _vec(force[j, 3:])), cross(_vec(local_pos[j]), f))
            _put(force[up, :3], _add(_vec(force[up, :3]), f))
            _put(force[up, 3:], _add(_vec(force[up, 3:]), n))


@kernel
def _link_world(frames, rot, pos, force, sensor_pos, out):
    """Write what each sensor's subtree exerts on it (the opposite of what its joint sends)."""
    for i in range(len(frames[0])):
        j = frames[0][i]
        link_f = times(rot[j], _vec(force[j, :3]))
        lever = _sub(_vec(pos[j]), _vec(sensor_pos[i]))
        link_n = _add(times(rot[j], _vec(force[j, 3:])), cross(lever, link_f))
        _put(out[i, :3], _scaled(-1.0, link_f))
        _put(out[i, 3:], _scaled(-1.0, link_n))


@kernel
def scratch(joints):
    """Return the arrays sample_loads works in, for `joints` joints (the universe included)."""
    return (np.empty((joints, 6)), np.empty((joints, 6)), np.empty((joints, 6)),
            np.empty((joints, 3, 3)), np.empty((joints, 3)))


@kernel
def sample_loads(tree, frames, link_gravity, q, v, a, moving, sensor_rot, sensor_pos, ee_rot,
                 ee_pos, link, inertial, ee_motion, rot, pos, work):
    """
    One sample's kinematics and link loads, written into the arrays given.

    sensor_rot (n, 3, 3), sensor_pos (n, 3): base <- nominal frame i; ee_rot, ee_pos
    likewise; link (n, 6): the links' own load on each sensor (base axes, moment about its
    origin; zero without link_gravity); inertial (n, 6): the part of it the motion adds
    (zero still); ee_motion (3, 3): the ee's angular velocity, angular acceleration and the
    acceleration of its origin without gravity, base axes; rot, pos (J, ...): every joint's
    frame in the base (Pinocchio's oMi). work: scratch(J), reused from sample to sample.
    """
    vel, acc, force, joint_rot, joint_pos = work
    rnea(tree, q, v, a, moving, rot, pos, vel, acc, force, joint_rot, joint_pos)
    sensor_joint, local_rot, local_pos, ee_joint, ee_local_rot, ee_local_pos = frames
    for i in range(len(sensor_joint)):
        j = sensor_joint[i]
        _product(rot[j], local_rot[i], sensor_rot[i])
        _put(sensor_pos[i], _add(_vec(pos[j]), times(rot[j], _vec(local_pos[i]))))
    j_rot = rot[ee_joint]
    arm = _vec(ee_local_pos)
    _product(j_rot, ee_local_rot, ee_rot)
    _put(ee_pos, _add(_vec(pos[ee_joint]), times(j_rot, arm)))
    ee_motion[:] = 0.0
    if moving:
        v_lin, w = _vec(vel[ee_joint, :3]), _vec(vel[ee_joint, 3:])
        alpha = _vec(acc[ee_joint, 3:])
        # a_gf carries -g as a base acceleration: take it out of the linear part.
        linear = _add(_vec(acc[ee_joint, :3]), times_t(j_rot, _vec(tree[11])))
        accel = _add(_add(linear, cross(w, v_lin)),
                     _add(cross(alpha, arm), cross(w, cross(w, arm))))
        _put(ee_motion[0], times(j_rot, w))
        _put(ee_motion[1], times(j_rot, alpha))
        _put(ee_motion[2], times(j_rot, accel))
    link[:] = 0.0
    inertial[:] = 0.0
    if link_gravity:
        _link_world(frames, rot, pos, force, sensor_pos, link)
        if moving:
            # The weight alone, by the same passes still: the rest is the motion's part.
            rnea(tree, q, v, a, False, rot, pos, vel, acc, force, joint_rot, joint_pos)
            _link_world(frames, rot, pos, force, sensor_pos, inertial)
            for i in range(len(sensor_joint)):
                for m in range(6):
                    inertial[i, m] = link[i, m] - inertial[i, m]


@kernel
def loads_one(floats, ints, link_gravity, q, v, a, moving):
    """sample_loads of one sample of a JointChain into new arrays: the estimator's step."""
    tree, frames = unpack(floats, ints)
    n, joints = len(frames[0]), len(tree[0])
    out = (np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((3, 3)), np.empty(3),
           np.empty((n, 6)), np.empty((n, 6)), np.empty((3, 3)), np.empty((joints, 3, 3)),
           np.empty((joints, 3)))
    sample_loads(tree, frames, link_gravity, q, v, a, moving, *out, scratch(joints))
    return out


@kernel
def loads_many(floats, ints, link_gravity, q, v, a, moving, sensor_rot, sensor_pos, ee_rot,
               ee_pos, link, inertial, ee_motion, rot, pos):
    """sample_loads of N samples (rows of q, v, a; of each output): the batch paths."""
    tree, frames = unpack(floats, ints)
    work = scratch(len(tree[0]))
    for k in range(len(q)):
        sample_loads(tree, frames, link_gravity, q[k], v[k], a[k], moving, sensor_rot[k],
                     sensor_pos[k], ee_rot[k], ee_pos[k], link[k], inertial[k], ee_motion[k],
                     rot[k], pos[k], work)
