"""What the demo hears during validation: the nodes' inputs, the truth, every ee_wrench."""
import time

from geometry_msgs.msg import WrenchStamped
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from torque_calib_ros.core.estimation.inputs import GaugeReader, JointStateReader
from torque_calib_ros.nodes.plumbing.robot_description import ROBOT_DESCRIPTION_QOS
from torque_calib_ros.nodes.sim import (parse_phase, PHASE_QOS, PHASE_TOPIC, ROUTINE_TOPIC,
                                        TRUE_WRENCH_TOPIC)
from torque_calib_ros.tools.demo.settings import NS
from torque_calib_ros.tools.validation import Phases


class Recorder:
    """
    What the demo hears during validation, keyed by stamp (nanoseconds).

    `events` holds the joint states and gauge samples as they arrived, in the form
    tools/replay.py's replay_messages takes (a bag's, with this process's receive times).
    """

    def __init__(self, session, sensor_names, joint_names, ee_topics):
        node = session.node
        self.joints = JointStateReader(joint_names)
        self.gauge_reader = GaugeReader(sensor_names, 'joint_state')
        self.routine = []
        self.recording = False
        self.positions, self.gauges, self.truth = {}, {}, {}
        self.events = []
        self.phases = Phases()
        self.outputs = {model: [] for model in ee_topics}
        self.heard = dict.fromkeys(ee_topics, 0)   # outputs before recording too
        node.create_subscription(String, ROUTINE_TOPIC, self._routine,
                                 ROBOT_DESCRIPTION_QOS)
        node.create_subscription(String, PHASE_TOPIC,
                                 lambda msg: self.phases.add(*parse_phase(msg.data)), PHASE_QOS)
        node.create_subscription(JointState, 'joint_states', self._joint_state,
                                 qos_profile_sensor_data)
        node.create_subscription(JointState, 'gauges', self._gauge, qos_profile_sensor_data)
        node.create_subscription(WrenchStamped, TRUE_WRENCH_TOPIC, self._truth,
                                 qos_profile_sensor_data)
        for model, topic in ee_topics.items():
            node.create_subscription(WrenchStamped, topic,
                                     lambda msg, model=model: self._output(model, msg),
                                     qos_profile_sensor_data)

    def _routine(self, msg):
        self.routine.append(msg.data)
        self.recording = msg.data == 'validation running'

    @staticmethod
    def _key(stamp):
        return stamp.sec * NS + stamp.nanosec

    def _joint_state(self, msg):
        if self.recording:
            read = self.joints.read(msg)
            if read is not None:   # None: a message that only updated some joints
                key = self._key(msg.header.stamp)
                self.positions[key] = read[0]
                self.events.append(('joint_state', key / NS, time.time()) + read)

    def _gauge(self, msg):
        if self.recording:
            key = self._key(msg.header.stamp)
            self.gauges[key] = self.gauge_reader.read(msg)[0]
            self.events.append(('gauge', key / NS, time.time(), self.gauges[key], None))

    def _truth(self, msg):
        if self.recording:
            self.truth[self._key(msg.header.stamp)] = wrench_list(msg)

    def _output(self, model, msg):
        self.heard[model] += 1
        if self.recording:
            self.outputs[model].append((self._key(msg.header.stamp), wrench_list(msg),
                                        msg.header.frame_id, time.time()))


def wrench_list(msg):
    f, m = msg.wrench.force, msg.wrench.torque
    return [f.x, f.y, f.z, m.x, m.y, m.z]
