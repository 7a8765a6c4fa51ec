"""Dropping bad input messages: counted by kind, one throttled warning per kind."""
from torque_calib_ros.core.errors import MessageError
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, stamp_seconds

# One warning per kind of dropped message per this many seconds; the count goes on.
WARNING_PERIOD = 2.0


class DropCounter:
    """
    Counts dropped messages by kind; says when a kind is due for a (throttled) warning.

    rclpy throttles per call site, which would let one kind of bad message hide another;
    this throttles per kind instead.
    """

    def __init__(self, period=WARNING_PERIOD):
        self.period = period
        self.counts = {}
        self._last_warned = {}
        self.unstamped_joint_states = 0   # read with their arrival time as the stamp

    def drop(self, kind, now):
        """Count one drop; True when this kind has not been warned about for `period`."""
        self.counts[kind] = self.counts.get(kind, 0) + 1
        last = self._last_warned.get(kind)
        if last is not None and now - last < self.period:
            return False
        self._last_warned[kind] = now
        return True

    def total(self):
        return sum(self.counts.values())


class InputDrops:
    """
    A node's reading of its input messages, dropping (counted, warned) what cannot be read.

    node: for its clock and log; drops: the DropCounter the node reports on /diagnostics.
    """

    def __init__(self, node, drops):
        self.node = node
        self.drops = drops

    def drop(self, error, now, what):
        """Count one dropped message; warn of its kind (throttled per kind)."""
        kind = f'{what}: {error.kind}'
        if self.drops.drop(kind, now):
            self.node.get_logger().warning(f'dropped {what}: {error} '
                                           f'({self.drops.counts[kind]} so far)')

    def read(self, reader, msg, now, what):
        """Read one message with `reader`: None when it is dropped."""
        try:
            return reader.read(msg)
        except MessageError as e:
            self.drop(e, now, what)
            return None

    def read_joint_state(self, joints, msg):
        """
        Return (now, stamp, positions, velocities) of a joint state, or None when dropped.

        joints: the JointStateReader; now: its arrival on the node's clock; stamp: its
        header's, or now if it has none.
        """
        now = clock_seconds(self.node.get_clock())
        read = self.read(joints, msg, now, 'joint state')
        if read is None:
            return None
        stamp = stamp_seconds(msg.header.stamp)
        if stamp is None and not self.drops.unstamped_joint_states:
            # Said once: the times the filters differentiate over are then DDS's delivery
            # times, which come in bursts.
            self.node.get_logger().warning('joint states carry no header stamp: their '
                                           'arrival times are used, and DDS delivers in '
                                           'bursts; stamp them for the motion to be right')
        if stamp is None:
            self.drops.unstamped_joint_states += 1
        return (now, now if stamp is None else stamp) + read
