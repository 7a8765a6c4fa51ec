"""
The solution F (base axes, moment about the ee origin) -> the wrench an estimator reports.

`in_frame` is the one definition, compiled (core.compiled): the estimator's step calls it
on one solution, `many` runs it in a loop over N. A force-only solution is padded with a
zero moment (and zero covariance) first.
"""
import numpy as np

from torque_calib_ros.core.compiled import kernel

# SolutionFrame.change: what in_frame does to F.
KEEP, ROTATE, SHIFT = 0, 1, 2


@kernel
def in_frame(change, ee_rot, ee_pos, x, x_cov, wrench, cov):
    """
    Write F = x (n,) and its covariance x_cov (n, n) as asked into wrench (6,), cov (6, 6).

    ROTATE: into ee axes, blockdiag(R^T, R^T); SHIFT: base axes about the base origin,
    m_0 = m_E + p_E x f; KEEP: as solved.
    """
    n = len(x)
    padded = np.zeros(6)
    padded[:n] = x
    padded_cov = np.zeros((6, 6))
    padded_cov[:n, :n] = x_cov
    change_matrix = np.eye(6)
    if change == ROTATE:
        change_matrix[:3, :3] = ee_rot.T
        change_matrix[3:, 3:] = ee_rot.T
    elif change == SHIFT:
        p = ee_pos
        change_matrix[3:, :3] = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]],
                                          [-p[1], p[0], 0.0]])
    wrench[:] = change_matrix @ padded
    cov[:] = change_matrix @ padded_cov @ change_matrix.T


@kernel
def in_frame_many(change, ee_rot, ee_pos, x, x_cov, wrench, cov):
    """in_frame of N solutions (a leading sample axis on every array)."""
    for k in range(len(x)):
        in_frame(change, ee_rot[k], ee_pos[k], x[k], x_cov[k], wrench[k], cov[k])


class SolutionFrame:
    """frame 'ee': ee axes; 'base' with moment_about 'frame': about the base origin."""

    def __init__(self, frame, moment_about, force_only):
        self.force_only = force_only
        # 'frame' is the moment about the origin of the output frame, as a ROS WrenchStamped
        # in that frame_id means it: the same as 'ee' for frame='ee'.
        self.change = (ROTATE if frame == 'ee' else
                       SHIFT if moment_about == 'frame' else KEEP)

    def one(self, ee_rot, ee_pos, x, x_cov):
        """Return (wrench, cov) of one solution x (n,), x_cov (n, n)."""
        wrench, cov = np.empty(6), np.empty((6, 6))
        in_frame(self.change, ee_rot, ee_pos, x, x_cov, wrench, cov)
        return wrench, cov

    def many(self, ee_rot, ee_pos, x, x_cov):
        """`one` of N solutions: ee_rot (N, 3, 3), ee_pos (N, 3), x (N, n), x_cov (N, n, n)."""
        wrench, cov = np.empty((len(x), 6)), np.empty((len(x), 6, 6))
        in_frame_many(self.change, ee_rot, ee_pos, x, x_cov, wrench, cov)
        return wrench, cov
