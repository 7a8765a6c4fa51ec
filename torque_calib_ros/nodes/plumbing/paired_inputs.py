"""The joint-state side of pairing gauges with joint states (the calibrate node)."""
from torque_calib_ros.core.estimation.pairing import JointSample
from torque_calib_ros.nodes.plumbing.drops import DropWarnings


class PairedInputs(DropWarnings):
    """
    The joint-state side of gauge / joint-state pairing of the calibrate node.

    The estimator hands its inputs to core.stream instead.

    The node sets `joints` (JointStateReader), `pairing` (PairingBuffer) and `drops`
    (DropCounter), and defines `_use_gauge(*held, may_hold)`, which pairs one gauge
    message; a gauge message held for a joint state that had not arrived yet is retried
    here when it does.
    """

    def _joint_state_read(self, now, stamp, positions, velocities):
        """Override to see every valid joint state (the calibrate node's still detection)."""

    def _joint_sample(self, stamp, arrival, positions, velocities):
        """Override to keep more than the positions with each joint state (the dynamics)."""
        return JointSample(stamp, arrival, positions)

    def _on_joint_state(self, msg):
        read = self._read_joint_state(msg)
        if read is None:
            return
        now, stamp, positions, velocities = read
        self._joint_state_read(now, stamp, positions, velocities)
        held = self.pairing.add(self._joint_sample(stamp, now, positions, velocities))
        if held is not None:
            self._use_gauge(*held, may_hold=False)
