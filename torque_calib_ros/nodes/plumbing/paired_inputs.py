"""The joint-state side of pairing gauges with joint states (the calibrate node)."""
from torque_calib_ros.core.errors import MessageError
from torque_calib_ros.core.estimation.pairing import JointSample
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, stamp_seconds


class PairedInputs:
    """
    The joint-state side of gauge / joint-state pairing of the calibrate node.

    The estimator hands its inputs to core.stream instead.

    The node sets `joints` (JointStateReader), `pairing` (PairingBuffer) and `drops`
    (DropCounter), and defines `_use_gauge(*held, may_hold)`, which pairs one gauge
    message; a gauge message held for a joint state that had not arrived yet is retried
    here when it does.
    """

    def _drop(self, error, now, what):
        kind = f'{what}: {error.kind}'
        if self.drops.drop(kind, now):
            self.get_logger().warning(f'dropped {what}: {error} '
                                      f'({self.drops.counts[kind]} so far)')

    def _joint_state_read(self, now, stamp, positions, velocities):
        """Override to see every valid joint state (the calibrate node's still detection)."""

    def _joint_sample(self, stamp, arrival, positions, velocities):
        """Override to keep more than the positions with each joint state (the dynamics)."""
        return JointSample(stamp, arrival, positions)

    def _on_joint_state(self, msg):
        now = clock_seconds(self.get_clock())
        try:
            positions, velocities = self.joints.read(msg)
        except MessageError as e:
            self._drop(e, now, 'joint state')
            return
        stamp = stamp_seconds(msg.header.stamp)
        stamp = now if stamp is None else stamp
        self._joint_state_read(now, stamp, positions, velocities)
        held = self.pairing.add(self._joint_sample(stamp, now, positions, velocities))
        if held is not None:
            self._use_gauge(*held, may_hold=False)
