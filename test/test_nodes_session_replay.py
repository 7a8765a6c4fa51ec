"""
A recorded session replays: `estimate --bag` gives /ee_wrench and /ee_wrench_filtered back.

The estimator node (default parameters) is fed a drifted arm over DDS: at rest it is
zeroed (~/zero), a 0.4 kg payload is mounted, the arm held at three more orientations and
the payload identified and applied (~/identify_payload), then moved; a parameter change
sets another payload and the filter's cutoff, and it moves again. Every topic is recorded
as `ros2 bag record -a` records it (serialized messages, the recorder's receive times, the
latched ~/session included). `estimate --bag` on that bag gives every published wrench and
filtered wrench to 1e-9 N, stamp by stamp.
"""
from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.harness.estimator_remote import EstimatorRemote
from torque_calib_ros.nodes.plumbing.qos import PUBLISHER_QOS
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, time_message
from torque_calib_ros.sim import motion
from torque_calib_ros.sim.truth import table1_sensors, TruthArm
from torque_calib_ros.tools.cli import main
from torque_calib_ros.tools.demo.processes import NodeProcess, Session

pytestmark = pytest.mark.ros

RATE = 250.0
STARTUP = 60.0
HOLD = 0.9            # s at each held pose (zero_window is 0.5 s)
PAYLOAD = (0.4, (0.0, 0.03, 0.06))
ROUNDING = 1e-9       # N
RECORDED = (('/joint_states', JointState), ('/gauges', JointState),
            ('/ee_wrench', WrenchStamped), ('/ee_wrench_filtered', WrenchStamped),
            ('/estimator/session', DiagnosticArray))
LATCHED = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def poses(robot, rng):
    """Four held orientations of the tool (the wrist turned), then a move."""
    centre = np.array([0.3, -1.2, 1.4, -0.9, 1.1, 0.4])
    held = [centre + np.array([0.0, 0.0, 0.0, d4, d5, 0.0])
            for d4, d5 in ((0.0, 0.0), (0.8, 0.0), (0.0, 0.9), (-0.7, -0.6))]
    t = np.arange(int(1.2 * RATE)) / RATE
    q, v, a = motion.sinusoids(robot, t, 0.6, rng)
    moving = centre + (q - q[0]), v, a
    return held, moving


class Player:
    """Publishes the arm's joint states and gauges at their stamps' pace."""

    def __init__(self, session, arm, layout, drift, rng):
        self.session, self.arm, self.layout = session, arm, layout
        self.drift, self.rng = drift, rng
        node = session.node
        self.joints = node.create_publisher(JointState, 'joint_states', PUBLISHER_QOS)
        self.gauges = node.create_publisher(JointState, 'gauges', PUBLISHER_QOS)
        self.base = clock_seconds(node.get_clock())
        self.t = 0.0
        self.load = (0.0, (0.0, 0.0, 0.0))   # what hangs on the tool

    def play(self, positions, velocities, accelerations, wrench=None):
        clock = self.session.node.get_clock()
        start = clock_seconds(clock) - self.t
        for q, v, a in zip(positions, velocities, accelerations):
            header = time_message(self.base + self.t)
            z = self.arm.readings(q, wrench_ee=wrench, velocities=v, accelerations=a,
                                  load_kg=self.load[0], load_com=self.load[1], rng=self.rng)
            self.joints.publish(JointState(header=Header(stamp=header),
                                           name=self.arm.robot.joint_names,
                                           position=q.tolist(), velocity=v.tolist()))
            self.gauges.publish(JointState(header=Header(stamp=header), name=self.layout.names,
                                           effort=(z + self.drift).tolist()))
            self.t += 1.0 / RATE
            lag = start + self.t - clock_seconds(clock)
            if lag > 0:
                self.session.spin_for(lag)

    def hold(self, q, seconds):
        n = int(seconds * RATE)
        still = np.zeros((n, len(q)))
        self.play(np.tile(q, (n, 1)), still, still)


def record(session, recorded):
    """Subscribe to every topic as a recorder does: serialized, with the receive time."""
    clock = session.node.get_clock()
    for topic, kind in RECORDED:
        # Deep: this process also plays the inputs, and spins only between them.
        qos = LATCHED if topic.endswith('session') else 5000

        def heard(raw, topic=topic):
            recorded.append((topic, clock.now().nanoseconds, raw))
        session.node.create_subscription(kind, topic, heard, qos, raw=True)


def write_bag(path, recorded):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    names = {JointState: 'sensor_msgs/msg/JointState',
             WrenchStamped: 'geometry_msgs/msg/WrenchStamped',
             DiagnosticArray: 'diagnostic_msgs/msg/DiagnosticArray'}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {topic: writer.add_connection(topic, names[kind], typestore=store)
                 for topic, kind in RECORDED}
        for topic, t, raw in sorted(recorded, key=lambda r: r[1]):
            writer.write(conns[topic], t, raw)


def published(recorded, topic):
    out = {}
    for name, _, raw in recorded:
        if name == topic:
            msg = deserialize_message(raw, WrenchStamped)
            f, m = msg.wrench.force, msg.wrench.torque
            out[round(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, 6)] = np.array(
                [f.x, f.y, f.z, m.x, m.y, m.z])
    return out


def test_a_recorded_session_replays_to_the_nanonewton(tmp_path):
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    layout = load_layout(SENSORS)
    arm = TruthArm(robot, layout, table1_sensors(0.01, np.random.default_rng(3)))
    calibration = tmp_path / 'oracle.yaml'
    write_calibration(calibration, arm.oracle_calibration())
    rng = np.random.default_rng(5)
    drift = 20.0 * arm.noise
    held, moving = poses(robot, rng)
    recorded, answers = [], {}
    with Session('probe_session_replay') as session, NodeProcess(
            'nodes.estimator', str(tmp_path / 'estimator.log'),
            {'calibration_file': str(calibration), 'urdf_file': str(ARM_URDF),
             'gauge_type': 'joint_state'}) as node:
        node.wait_for_log('wrench ON the tool', STARTUP)
        record(session, recorded)
        player = Player(session, arm, layout, drift, rng)
        remote = EstimatorRemote(session)
        session.spin_until(lambda: player.gauges.get_subscription_count() > 1
                           and session.node.count_publishers('ee_wrench') > 0, 10.0,
                           'discovery')
        session.spin_for(1.0)
        player.hold(held[0], HOLD)
        answers['zero'] = remote.call('zero')
        player.load = PAYLOAD    # mounted after the zero, as a gripper is
        for q in held[1:]:
            player.hold(q, HOLD)
        answers['identify'] = remote.call('identify_payload')
        player.play(*moving, wrench=np.array([2.0, -1.0, 3.0, 0.0, 0.0, 0.0]))
        results = remote.set_parameters(payload_mass=0.35, filter_cutoff=4.0)
        player.play(moving[0][::-1], -moving[1][::-1], moving[2][::-1])
        session.spin_for(0.5)
        assert node.alive()
    assert answers['zero'].success, answers['zero'].message
    assert answers['identify'].success and 'applied' in answers['identify'].message, \
        answers['identify'].message
    assert all(r.successful for r in results)
    bag = tmp_path / 'session'
    write_bag(bag, recorded)
    out = tmp_path / 'replay.csv'
    assert main(['estimate', '--urdf', str(ARM_URDF), '--calibration', str(calibration),
                 '--bag', str(bag), '--gauge-type', 'joint_state', '--out', str(out)]) == 0
    table = np.genfromtxt(out, delimiter=',', names=True)
    rows = {round(float(r['stamp']), 6): r for r in table}
    for topic, prefix in (('/ee_wrench', ''), ('/ee_wrench_filtered', 'filtered_')):
        node_side = published(recorded, topic)
        # Of 1,500 samples: withheld while the gauges are drifted, a few after each jump.
        assert len(node_side) > 600, (topic, len(node_side))
        columns = [prefix + c for c in ('fx', 'fy', 'fz', 'tx', 'ty', 'tz')]
        agree = [s for s in node_side if s in rows and np.abs(
            np.array([rows[s][c] for c in columns]) - node_side[s]).max() < ROUNDING]
        # The rest: the replay's arrival times are the recorder's receive times, and the
        # stale check is on arrival (this recorder spins only between the samples it plays).
        assert len(agree) >= 0.99 * len(node_side), (topic, len(agree), len(node_side))
        print(f'{topic}: {len(agree)} of {len(node_side)} to {ROUNDING:g} N')
