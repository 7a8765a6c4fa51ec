"""
The joint tree of a LoadModel, read once from Pinocchio into the arrays its kernels take.

Every constant (joint placements, motion subspaces, inertias, gravity, the sensors' and the
ee's frames) is read from the Pinocchio model the LoadModel holds, never from the URDF
again. Each joint's own transform comes from its motion subspace S, constant in its frame
for the 1-dof joints a Robot has: a rotation about S's angular part (revolute, continuous)
or a slide along its linear part.
"""
import numpy as np
import pinocchio as pin

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.robot import skew_stack


class JointChain:
    """
    The tree and the frames on it, packed for load_kernel as `floats` and `ints` (1-D).

    tree: parent (J,), revolute (J,), placement rotation (J, 3, 3) and translation (J, 3),
    S's linear and angular parts (J, 3), Rodrigues' two terms premultiplied by the
    placement (J, 3, 3) each, mass (J,), CoM (J, 3), rotational inertia about it (J, 3, 3),
    gravity (3,); J counts the universe (joint 0). frames: each sensor's joint (n,) and its
    nominal frame there (n, 3, 3), (n, 3); the ee's joint and frame. Two flat arrays
    because numba types a tuple argument element by element in Python (about 0.5 us each)
    and a flat array in C: load_kernel.unpack gives the tuples back inside the kernels.
    """

    def __init__(self, load_model):
        model = load_model.model
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        count = model.njoints
        motion = np.array([np.asarray(data.joints[j].S).reshape(6) if j else np.zeros(6)
                           for j in range(count)])
        revolute = np.linalg.norm(motion[:, 3:], axis=1) > 0.5
        for j in range(1, count):
            if revolute[j] and np.linalg.norm(motion[j, :3]) > 1e-12:
                # A URDF has none; the kernel's transform would be wrong for one.
                raise InputError(f'joint {model.names[j]!r} is a screw joint: only revolute '
                                 'and prismatic joints are supported')
        rotation = np.array([model.jointPlacements[j].rotation for j in range(count)])
        # Rodrigues' formula premultiplied by the placement: R0 exp(q [w]) =
        # R0 + sin q (R0 [w]) + (1 - cos q) (R0 [w]^2).
        skews = skew_stack(motion[:, 3:])
        inertias = [model.inertias[j] for j in range(count)]
        local = np.stack([p.homogeneous for p in load_model.sensor_placement])
        ee = model.frames[load_model.ee_frame_id]
        # In load_kernel.unpack's order.
        self.floats = np.concatenate([np.ravel(x) for x in (
            rotation, [model.jointPlacements[j].translation for j in range(count)],
            motion[:, :3], motion[:, 3:], rotation @ skews, rotation @ skews @ skews,
            [i.mass for i in inertias], [i.lever for i in inertias],
            [i.inertia for i in inertias], model.gravity.linear, local[:, :3, :3],
            local[:, :3, 3], ee.placement.rotation, ee.placement.translation)])
        self.ints = np.concatenate([[count, len(local), ee.parentJoint],
                                    [model.parents[j] for j in range(count)], revolute,
                                    load_model.sensor_joint]).astype(np.int64)
        # Read-only: numba then refuses to compile a kernel that writes into a constant.
        self.floats.setflags(write=False)
        self.ints.setflags(write=False)
        self.link_gravity = bool(load_model.link_gravity)
        self.joints = count - 1
        self.sensors = len(local)
