"""
Fast form of LoadModel.evaluate (the reference, Pinocchio's RNEA) over N samples at once.

Pinocchio is called per configuration, and reading its results back into Python costs
more than the call itself (tens of microseconds a sample). So the recursive Newton-Euler
algorithm is written out here over N samples at a time: a forward pass of the joints'
placements, velocities and accelerations (gravity as a base acceleration, as Pinocchio's
a_gf), a backward pass of the forces each joint transmits. Every constant (joint
placements, motion subspaces, inertias, gravity) is read from the Pinocchio model the
reference evaluates, never from the URDF again. Each joint's own transform comes from its
motion subspace S, constant in its frame for the 1-dof joints a Robot has: a rotation
about S's angular part (revolute, continuous) or a slide along its linear part. Spatial
vectors are [linear; angular] as in Pinocchio. test_kinematics_many checks JointChain.rnea
against pinocchio.rnea and BatchLoadModel against LoadModel to 1e-10 on random arms.
"""
from dataclasses import dataclass, fields
from typing import Optional

import numpy as np
import pinocchio as pin

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.robot import cross_rows, rotate_rows, skew_stack

# Samples a block where a caller walks a whole file: keeps the temporaries in cache and the
# memory flat in the length of the file.
BLOCK = 2048


def joined(cls, parts):
    """Concatenate the array fields of dataclass instances `parts`; None stays None."""
    return cls(*(None if getattr(parts[0], f.name) is None
                 else np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)))


def _transpose(r):
    return np.swapaxes(r, -1, -2)


def _act_inverse(rot, pos, linear, angular):
    """Motion seen from the child frame: M^-1 . (linear, angular) for M = (rot, pos)."""
    rt = _transpose(rot)
    return rotate_rows(rt, linear - cross_rows(pos, angular)), rotate_rows(rt, angular)


class JointChain:
    """The joint tree of a Pinocchio model, read once for BatchLoadModel's fast RNEA."""

    def __init__(self, model):
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        self.parent = [model.parents[j] for j in range(model.njoints)]
        placements = [model.jointPlacements[j] for j in range(model.njoints)]
        self.rotation = [np.array(p.rotation) for p in placements]
        self.translation = [np.array(p.translation) for p in placements]
        motion = [np.asarray(data.joints[j].S).reshape(6) if j else np.zeros(6)
                  for j in range(model.njoints)]
        self.linear = [m[:3].copy() for m in motion]
        self.angular = [m[3:].copy() for m in motion]
        self.revolute = [bool(np.linalg.norm(m[3:]) > 0.5) for m in motion]
        for j, m in enumerate(motion):
            if self.revolute[j] and np.linalg.norm(m[:3]) > 1e-12:
                # A URDF has none; the transform below would be wrong for one.
                raise InputError(f'joint {model.names[j]!r} is a screw joint: only revolute '
                                 'and prismatic joints are supported')
        # Rodrigues' formula premultiplied by the placement: R0 exp(q [w]) =
        # R0 + sin q (R0 [w]) + (1 - cos q) (R0 [w]^2).
        skews = skew_stack(np.reshape(self.angular, (-1, 3)))
        self.rodrigues = [(r @ k, r @ k @ k) for r, k in zip(self.rotation, skews)]
        inertias = [model.inertias[j] for j in range(model.njoints)]
        self.mass = [float(i.mass) for i in inertias]
        self.com = [np.array(i.lever) for i in inertias]
        self.inertia = [np.array(i.inertia) for i in inertias]
        self.gravity = np.array(model.gravity.linear)
        self.count = model.njoints

    def joint_transform(self, j, q):
        """(rot, pos) of joint j's parent-side frame <- its child frame at positions q (N,)."""
        n = len(q)
        if self.revolute[j]:
            once, twice = self.rodrigues[j]
            rot = (self.rotation[j] + np.sin(q)[:, None, None] * once
                   + (1.0 - np.cos(q))[:, None, None] * twice)
            return rot, np.broadcast_to(self.translation[j], (n, 3))
        slide = q[:, None] * self.linear[j]
        return (np.broadcast_to(self.rotation[j], (n, 3, 3)),
                self.translation[j] + slide @ self.rotation[j].T)

    def inertia_times(self, j, linear, angular):
        """Spatial momentum of body j's inertia for the motion (linear, angular)."""
        force = self.mass[j] * (linear - cross_rows(self.com[j], angular))
        return force, angular @ self.inertia[j].T + cross_rows(self.com[j], force)

    def placements(self, q):
        """Return (local, world): per joint id, its (rot, pos) in its parent and in the base."""
        n = len(q)
        world = [(np.broadcast_to(np.eye(3), (n, 3, 3)), np.zeros((n, 3)))]
        local = [None]
        for j in range(1, self.count):
            rot, pos = self.joint_transform(j, q[:, j - 1])
            local.append((rot, pos))
            p_rot, p_pos = world[self.parent[j]]
            world.append((p_rot @ rot, p_pos + rotate_rows(p_rot, pos)))
        return local, world

    def rnea(self, q, v=None, a=None):
        """
        Fast form of pinocchio.rnea: placements, velocities, accelerations, forces.

        Return lists indexed by joint id: (rot, pos) world placements, v, a_gf (with -g at
        the base) and f as (linear, angular) pairs in each joint's frame, like Pinocchio's
        oMi, v, a_gf, f.
        v and a None: still, the weight alone (velocities zero, not returned: None).
        """
        n = len(q)
        zero = np.zeros((n, 3))
        local, world = self.placements(q)
        vel, acc, force = [(zero, zero)], [(np.broadcast_to(-self.gravity, (n, 3)), zero)], [None]
        for j in range(1, self.count):
            rot, pos = local[j]
            a_lin, a_ang = _act_inverse(rot, pos, *acc[self.parent[j]])
            if v is None:
                # The terms in v and a below are exact zeros: the weight is I a_gf alone.
                acc.append((a_lin, a_ang))
                force.append(self.inertia_times(j, a_lin, a_ang))
                continue
            k = j - 1
            sv_lin, sv_ang = v[:, k:j] * self.linear[j], v[:, k:j] * self.angular[j]
            lin, ang = _act_inverse(rot, pos, *vel[self.parent[j]])
            lin, ang = lin + sv_lin, ang + sv_ang
            vel.append((lin, ang))
            # + S qdd + v x (S qd)
            a_lin = (a_lin + a[:, k:j] * self.linear[j] + cross_rows(ang, sv_lin)
                     + cross_rows(lin, sv_ang))
            a_ang = a_ang + a[:, k:j] * self.angular[j] + cross_rows(ang, sv_ang)
            acc.append((a_lin, a_ang))
            i_a = self.inertia_times(j, a_lin, a_ang)
            i_v = self.inertia_times(j, lin, ang)
            # f = I a + v x* (I v)
            force.append((i_a[0] + cross_rows(ang, i_v[0]),
                          i_a[1] + cross_rows(ang, i_v[1]) + cross_rows(lin, i_v[0])))
        for j in range(self.count - 1, 0, -1):
            p = self.parent[j]
            if p:
                rot, pos = local[j]
                f = rotate_rows(rot, force[j][0])
                force[p] = (force[p][0] + f,
                            force[p][1] + rotate_rows(rot, force[j][1]) + cross_rows(pos, f))
        return world, None if v is None else vel, acc, force


@dataclass
class KinematicsMany:
    """Fast form of core.model.robot.Kinematics: every field with a leading sample axis."""

    sensor_rotation: np.ndarray          # (N, n, 3, 3)
    sensor_position: np.ndarray          # (N, n, 3)
    ee_rotation: np.ndarray              # (N, 3, 3)
    ee_position: np.ndarray              # (N, 3)
    link_world: np.ndarray               # (N, n, 6)
    ee_angular_velocity: np.ndarray      # (N, 3)
    ee_angular_acceleration: np.ndarray  # (N, 3)
    ee_acceleration: np.ndarray          # (N, 3)
    # Still samples: every joint's frame in the base by joint id (Pinocchio's oMi), so that
    # the links' regressor (link_inertia.GravityRegressor) need not place them again.
    joint_rotation: Optional[np.ndarray] = None   # (N, joints + 1, 3, 3)
    joint_position: Optional[np.ndarray] = None   # (N, joints + 1, 3)

    def take(self, rows, sensors):
        """Return the kinematics of some samples (rows) and sensors (an index of the n)."""
        joints = [None if f is None else f[rows]
                  for f in (self.joint_rotation, self.joint_position)]
        return KinematicsMany(
            self.sensor_rotation[rows][:, sensors], self.sensor_position[rows][:, sensors],
            self.ee_rotation[rows], self.ee_position[rows], self.link_world[rows][:, sensors],
            self.ee_angular_velocity[rows], self.ee_angular_acceleration[rows],
            self.ee_acceleration[rows], *joints)

    def loads(self, wrench):
        """Fast form of Kinematics' wrench_maps() @ F + link_load: L_i (N, n, 6), F (N, 6)."""
        rt = _transpose(self.sensor_rotation)
        force = wrench[:, None, :3] + self.link_world[..., :3]
        lever = self.ee_position[:, None, :] - self.sensor_position
        moment = (wrench[:, None, 3:] + cross_rows(lever, wrench[:, None, :3])
                  + self.link_world[..., 3:])
        return np.concatenate([rotate_rows(rt, force), rotate_rows(rt, moment)], axis=-1)

    def point_mass_wrench(self, mass, com_ee, gravity):
        """Fast form of Kinematics.point_mass_wrench: mass (N,), com_ee (N, 3) or (3,)."""
        arm = rotate_rows(self.ee_rotation, np.broadcast_to(com_ee, self.ee_position.shape))
        w = self.ee_angular_velocity
        accel = (self.ee_acceleration + cross_rows(self.ee_angular_acceleration, arm)
                 + cross_rows(w, cross_rows(w, arm)))
        force = np.asarray(mass, dtype=float)[..., None] * (np.asarray(gravity) - accel)
        return np.concatenate([force, cross_rows(arm, force)], axis=-1)


class BatchLoadModel:
    """Fast form of a LoadModel's evaluate (the reference) over N samples at once."""

    def __init__(self, load_model):
        model = load_model.model
        self.loads = load_model
        self.chain = JointChain(model)
        self.sensor_joint = list(load_model.sensor_joint)
        self.sensor_local = np.stack([p.homogeneous for p in load_model.sensor_placement])
        ee = model.frames[load_model.ee_frame_id]
        self.ee_joint, self.ee_local = ee.parentJoint, ee.placement.homogeneous

    def world_placements(self, positions):
        """Return (rot, pos) of every joint frame in the base, by joint id: Pinocchio's oMi."""
        return self.chain.placements(np.asarray(positions, dtype=float))[1]

    def evaluate_all(self, positions):
        """Evaluate N still samples by blocks, joined into one KinematicsMany."""
        parts = [self.evaluate(positions[start:start + BLOCK])
                 for start in range(0, len(positions), BLOCK)]
        if not parts:
            parts = [self.evaluate(np.zeros((1, len(self.loads.robot.joint_names))))]
            return parts[0].take(slice(0, 0), slice(None))
        return joined(KinematicsMany, parts)

    def theoretical_loads(self, positions, mass, com_ee):
        """Fast form of LoadModel.theoretical_loads: (N, n, 6) under mass (N,) at com_ee."""
        out = []
        for start in range(0, len(positions), BLOCK):
            block = slice(start, start + BLOCK)
            kin = self.evaluate(positions[block])
            out.append(kin.loads(kin.point_mass_wrench(mass[block], com_ee[block],
                                                       self.loads.robot.gravity)))
        return np.concatenate(out) if out else np.zeros((0, len(self.sensor_joint), 6))

    def evaluate(self, positions, velocities=None, accelerations=None):
        """
        Fast form of LoadModel.evaluate: positions (N, joints) in joint_names order.

        velocities and accelerations (N, joints), None for still, as evaluate's v and a.
        """
        positions = np.asarray(positions, dtype=float)
        n = len(positions)
        moving = velocities is not None or accelerations is not None
        v = a = None
        if moving:
            still = np.zeros_like(positions)
            v = still if velocities is None else np.asarray(velocities, dtype=float)
            a = still if accelerations is None else np.asarray(accelerations, dtype=float)
        world, vel, acc, force = self.chain.rnea(positions, v, a)
        rot = np.stack([world[j][0] for j in self.sensor_joint], axis=1)
        pos = np.stack([world[j][1] for j in self.sensor_joint], axis=1)
        sensor_rot = rot @ self.sensor_local[:, :3, :3]
        sensor_pos = pos + rotate_rows(rot, self.sensor_local[:, :3, 3])
        j_rot, j_pos = world[self.ee_joint]
        ee_rot = j_rot @ self.ee_local[:3, :3]
        ee_pos = j_pos + rotate_rows(j_rot, self.ee_local[:3, 3])
        if self.loads.link_gravity:
            # The subtree exerts the opposite of what joint j transmits to it (see evaluate).
            local_f = -np.stack([force[j][0] for j in self.sensor_joint], axis=1)
            local_n = -np.stack([force[j][1] for j in self.sensor_joint], axis=1)
            link_f = rotate_rows(rot, local_f)
            link_n = rotate_rows(rot, local_n) + cross_rows(pos - sensor_pos, link_f)
            link = np.concatenate([link_f, link_n], axis=-1)
        else:
            link = np.zeros(sensor_pos.shape[:2] + (6,))
        if not moving:
            zero = np.zeros((n, 3))
            return KinematicsMany(sensor_rot, sensor_pos, ee_rot, ee_pos, link, zero, zero,
                                  zero, np.stack([r for r, _ in world], axis=1),
                                  np.stack([p for _, p in world], axis=1))
        (v_lin, w), (a_lin, alpha) = vel[self.ee_joint], acc[self.ee_joint]
        # a_gf carries -g as a base acceleration: take it out of the linear part.
        linear = a_lin + self.chain.gravity @ j_rot
        arm = self.ee_local[:3, 3]
        accel = (linear + cross_rows(w, v_lin) + cross_rows(alpha, arm)
                 + cross_rows(w, cross_rows(w, arm)))
        return KinematicsMany(sensor_rot, sensor_pos, ee_rot, ee_pos, link,
                              rotate_rows(j_rot, w), rotate_rows(j_rot, alpha),
                              rotate_rows(j_rot, accel))
