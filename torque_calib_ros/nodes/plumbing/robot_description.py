"""Where a node's URDF comes from: its parameters, or the robot_description topic."""
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from torque_calib_ros.core.errors import InputError

# robot_state_publisher serves the URDF this way: a late subscriber still gets it.
ROBOT_DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
ROBOT_DESCRIPTION_TOPIC = 'robot_description'


def urdf_from_parameters(robot_description, urdf_file):
    """Return the URDF text the parameters give, or None when the topic has to give it."""
    if robot_description and urdf_file:
        raise InputError('set robot_description or urdf_file, not both')
    if robot_description:
        return robot_description
    if urdf_file:
        try:
            with open(urdf_file, 'r', encoding='utf-8') as f:
                return f.read()
        except OSError as e:
            raise InputError(f'cannot read urdf_file {urdf_file}: {e.strerror}') from None
    return None


class RobotDescription:
    """
    The URDF from the parameters, else the first one on the robot_description topic.

    `start(urdf)` builds the node's robot; an InputError from it at start-up propagates, and
    from the topic it makes the node fail (node.fail). A later, different URDF is ignored:
    samples and calibrations belong to the model the node started with.
    """

    def __init__(self, node, robot_description, urdf_file, start):
        self.node = node
        self._start = start
        self.urdf = urdf_from_parameters(robot_description, urdf_file)
        if self.urdf is not None:
            start(self.urdf)
            return
        node.get_logger().info('waiting for the URDF on topic robot_description')
        self._subscription = node.create_subscription(
            String, ROBOT_DESCRIPTION_TOPIC, self._received, ROBOT_DESCRIPTION_QOS)

    def _received(self, msg):
        if self.urdf is None:
            try:
                self._start(msg.data)
            except InputError as e:
                self.node.fail(f'robot_description topic: {e}')
                return
            self.urdf = msg.data
        elif msg.data != self.urdf:
            self.node.get_logger().warning(
                'robot_description changed; still using the first one (restart the node to '
                'use the new one)')
