"""
The messages a node reads and writes: the gauges' classes, its readers, a wrench filled in.

Reading a message into arrays is core/estimation/inputs.py's (ROS-free, shared with bag
reading and the demo); what is left here is the message class of each gauge type.
"""
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from torque_calib_ros.core.estimation import inputs
from torque_calib_ros.core.estimation.inputs import JointStateReader

__all__ = ['fill_wrench', 'GAUGE_MESSAGE', 'GaugeReader', 'JointStateReader']

# The classes of core's GAUGE_TYPES (their type names), by gauge type.
GAUGE_MESSAGE = {'array': Float64MultiArray, 'joint_state': JointState}


class GaugeReader(inputs.GaugeReader):
    """core's GaugeReader with the message class of its gauge type (message_type)."""

    def __init__(self, sensor_names, gauge_type):
        super().__init__(sensor_names, gauge_type)
        self.message_type = GAUGE_MESSAGE[gauge_type]


def fill_wrench(msg, wrench):
    """Set a WrenchStamped's force and torque from a wrench [f; m] (6 floats)."""
    f, m = msg.wrench.force, msg.wrench.torque
    # tolist: Python floats, as the message's fields take them, in one call.
    f.x, f.y, f.z, m.x, m.y, m.z = np.asarray(wrench, dtype=float).tolist()
