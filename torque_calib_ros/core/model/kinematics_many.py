"""
LoadModel.evaluate over N samples at once: the compiled kernel (load_kernel) in a loop.

Pinocchio is called per configuration, and reading its results back into Python costs
more than the call itself (tens of microseconds a sample); the kernel computes the same
kinematics and loads from the model's constants (joint_chain) and is what the estimator's
per-sample step runs too. test_load_kernel checks it against Pinocchio's rnea, placements
and LoadModel.evaluate to 1e-10 on random arms.
"""
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields

import numpy as np

from torque_calib_ros.core.forked import cores
from torque_calib_ros.core.model.joint_chain import JointChain
from torque_calib_ros.core.model.load_kernel import loads_many
from torque_calib_ros.core.model.robot import cross_rows, point_mass_wrench, rotate_rows

# Samples a block where a caller walks a whole file: keeps the temporaries in cache and the
# memory flat in the length of the file.
BLOCK = 2048


def over_blocks(work, count):
    """
    Return [work(block) for each BLOCK-sized slice of range(count)], in order.

    The kernels release the GIL (core.compiled), so the blocks after the first run on a
    thread per core the process may use: the same numbers (each block is computed alone)
    in about half the time on two cores. The first runs alone, so that its kernels are
    loaded (or compiled) before any thread asks for them.
    """
    blocks = [slice(s, s + BLOCK) for s in range(0, count, BLOCK)]
    workers = min(cores(), len(blocks) - 1)
    if workers < 2:
        return [work(b) for b in blocks]
    first = work(blocks[0])
    with ThreadPoolExecutor(workers) as pool:
        return [first] + list(pool.map(work, blocks[1:]))


def joined(cls, parts):
    """Concatenate the array fields of dataclass instances `parts`; None stays None."""
    return cls(*(None if getattr(parts[0], f.name) is None
                 else np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)))


@dataclass
class KinematicsMany:
    """load_kernel.sample_loads' arrays of N samples: every field with a leading sample axis."""

    sensor_rotation: np.ndarray          # (N, n, 3, 3) base <- nominal frame i
    sensor_position: np.ndarray          # (N, n, 3)
    ee_rotation: np.ndarray              # (N, 3, 3)
    ee_position: np.ndarray              # (N, 3)
    link_world: np.ndarray               # (N, n, 6) the links' own load, base axes
    link_inertial: np.ndarray            # (N, n, 6) the part of it the motion adds
    # (N, 3, 3) rows: the ee's angular velocity, angular acceleration, acceleration (base).
    ee_motion: np.ndarray
    # Every joint's frame in the base by joint id (Pinocchio's oMi), so that the links'
    # regressor (link_inertia.GravityRegressor) need not place them again.
    joint_rotation: np.ndarray           # (N, joints + 1, 3, 3)
    joint_position: np.ndarray           # (N, joints + 1, 3)

    def take(self, rows, sensors):
        """Return the kinematics of some samples (rows) and sensors (an index of the n)."""
        return KinematicsMany(
            self.sensor_rotation[rows][:, sensors], self.sensor_position[rows][:, sensors],
            self.ee_rotation[rows], self.ee_position[rows], self.link_world[rows][:, sensors],
            self.link_inertial[rows][:, sensors], self.ee_motion[rows],
            self.joint_rotation[rows], self.joint_position[rows])

    def loads(self, wrench):
        """Kinematics' wrench_maps() @ F + link_load of N samples: L_i (N, n, 6), F (N, 6)."""
        rt = np.swapaxes(self.sensor_rotation, -1, -2)
        force = wrench[:, None, :3] + self.link_world[..., :3]
        lever = self.ee_position[:, None, :] - self.sensor_position
        moment = (wrench[:, None, 3:] + cross_rows(lever, wrench[:, None, :3])
                  + self.link_world[..., 3:])
        return np.concatenate([rotate_rows(rt, force), rotate_rows(rt, moment)], axis=-1)

    def point_mass_wrench(self, mass, com_ee, gravity):
        """robot.point_mass_wrench of every sample: mass (N,), com_ee (N, 3) or (3,)."""
        return point_mass_wrench(mass, com_ee, gravity, self.ee_rotation, self.ee_motion)


class BatchLoadModel:
    """A LoadModel's evaluate over N samples at once, by the compiled kernel."""

    def __init__(self, load_model):
        self.loads = load_model
        self.chain = JointChain(load_model)

    def theoretical_loads(self, positions, mass, com_ee):
        """LoadModel.theoretical_loads of N samples: (N, n, 6) under mass (N,) at com_ee."""
        def block_loads(block):
            kin = self.evaluate(positions[block])
            return kin.loads(kin.point_mass_wrench(mass[block], com_ee[block],
                                                   self.loads.robot.gravity))

        out = over_blocks(block_loads, len(positions))
        return np.concatenate(out) if out else np.zeros((0, self.chain.sensors, 6))

    def evaluate(self, positions, velocities=None, accelerations=None):
        """
        LoadModel.evaluate of N samples: positions (N, joints) in joint_names order.

        velocities and accelerations (N, joints), None for still, as evaluate's v and a.
        """
        positions = np.ascontiguousarray(positions, dtype=float)
        moving = velocities is not None or accelerations is not None
        still = np.zeros_like(positions)
        v, a = (still if x is None else np.ascontiguousarray(x, dtype=float)
                for x in (velocities, accelerations))
        n, sensors, joints = len(positions), self.chain.sensors, self.chain.joints + 1
        kin = KinematicsMany(np.empty((n, sensors, 3, 3)), np.empty((n, sensors, 3)),
                             np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, sensors, 6)),
                             np.empty((n, sensors, 6)), np.empty((n, 3, 3)),
                             np.empty((n, joints, 3, 3)), np.empty((n, joints, 3)))
        outputs = [getattr(kin, f.name) for f in fields(KinematicsMany)]

        def fill(block):
            loads_many(self.chain.floats, self.chain.ints, self.chain.link_gravity,
                       positions[block], v[block], a[block], moving,
                       *(out[block] for out in outputs))

        over_blocks(fill, n)
        return kin
