"""
The solution F (base axes, moment about the ee origin) -> the wrench an estimator reports.

`one` is the reference (the per-sample step), `many` its fast form over N samples, checked
against it by test_estimation_many; both pad a force-only solution the same way and take
the moment shift's matrix from the same skew_stack.
"""
import numpy as np

from torque_calib_ros.core.model.robot import skew_stack


class SolutionFrame:
    """frame 'ee': ee axes; 'base' with moment_about 'frame': about the base origin."""

    def __init__(self, frame, moment_about, force_only):
        self.force_only = force_only
        # 'frame' is the moment about the origin of the output frame, as a ROS WrenchStamped
        # in that frame_id means it: the same as 'ee' for frame='ee'.
        self.change = ('rotate' if frame == 'ee' else
                       'shift' if moment_about == 'frame' else None)
        self._to_ee = np.zeros((6, 6))   # blockdiag(R^T, R^T), filled per sample

    def padded(self, x, x_cov):
        """Return (wrench, cov) of 6 components: a force-only solution's moment is zero."""
        if not self.force_only:
            return x, x_cov
        wrench = np.zeros(x.shape[:-1] + (6,))
        wrench[..., :3] = x
        if x_cov is None:
            return wrench, None
        cov = np.zeros(x_cov.shape[:-2] + (6, 6))
        cov[..., :3, :3] = x_cov
        return wrench, cov

    def one(self, kin, x, x_cov):
        """Return (wrench, cov) of one solution x (n,), x_cov (n, n): the reference."""
        wrench, cov = self.padded(x, x_cov)
        if self.change == 'rotate':
            rot = self._to_ee
            rot[:3, :3] = rot[3:, 3:] = kin.ee_rotation.T
            return rot.dot(wrench), rot.dot(cov).dot(rot.T)
        if self.change == 'shift':
            # Base axes about the base origin: m_0 = m_E + p_E x f.
            shift = np.eye(6)
            shift[3:, :3] = skew_stack(kin.ee_position[None, :])[0]
            return shift @ wrench, shift @ cov @ shift.T
        return wrench, cov

    def many(self, kin, x, x_cov):
        """Fast form of `one` for N samples: x (N, n), x_cov (N, n, n) or None."""
        wrench, cov = self.padded(x, x_cov)
        n = len(wrench)
        if self.change == 'rotate':
            change = np.zeros((n, 6, 6))
            change[:, :3, :3] = change[:, 3:, 3:] = np.swapaxes(kin.ee_rotation, -1, -2)
        elif self.change == 'shift':
            change = np.broadcast_to(np.eye(6), (n, 6, 6)).copy()
            change[:, 3:, :3] = skew_stack(kin.ee_position)
        else:
            return wrench, cov
        return ((change @ wrench[..., None])[..., 0],
                None if cov is None else change @ cov @ np.swapaxes(change, -1, -2))
