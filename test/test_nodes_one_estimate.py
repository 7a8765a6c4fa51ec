"""
The node's /ee_wrench is the offline replay's, to rounding, on a stream users have.

A rig that jumps between held poses every 10 ms (velocities zero, which is true), with a
gauge message the node must drop and a 60-sigma bias on one gauge half way: the estimator
node with its default parameters publishes; the same messages go through the stream core
offline (tools/replay.py) and, recorded as a bag, through `estimate --bag`. Every wrench
the node publishes is the offline one of the same stamp to 1e-9 N, the faulty sensor is
named, and the three paths publish the same samples.
"""
from conftest import ARM_URDF
import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState
from test_nodes_estimator import Arm, Feed, force, moment, STARTUP
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.files.calibration_file import read_calibration
from torque_calib_ros.nodes.plumbing.stamps import time_message
from torque_calib_ros.tools.cli import main
from torque_calib_ros.tools.demo.processes import NodeProcess, Session
from torque_calib_ros.tools.replay import pipeline_of, replay_messages
from user_inputs import CENTRE, SPREAD

pytestmark = pytest.mark.ros

RATE = 200.0    # Hz: slow enough that best-effort loopback loses nothing
POSES = 120
HOLD = 2        # samples a pose is held
BAD_SAMPLE = 37           # a gauge message with a NaN, which every path drops
FAULT_FROM = POSES * HOLD // 2
ROUNDING = 1e-9           # N, N m
TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types


def stamp_msg(t):
    ns = int(round(t * 1e9))
    return T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)


def write_bag(path, messages, joint_names, sensor_names):
    """Write the messages as the node heard them, as a recorder writes them (mcap)."""
    empty = np.array([], dtype=float)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        joints = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState',
                                       typestore=TS)
        gauges = writer.add_connection('/gauges', 'sensor_msgs/msg/JointState', typestore=TS)
        for kind, t, arrival, values, velocities in messages:
            header = T['std_msgs/msg/Header'](stamp=stamp_msg(t), frame_id='')
            if kind == 'joint_state':
                msg = T['sensor_msgs/msg/JointState'](
                    header=header, name=joint_names, position=np.asarray(values),
                    velocity=np.asarray(velocities), effort=empty)
                conn = joints
            else:
                msg = T['sensor_msgs/msg/JointState'](
                    header=header, name=sensor_names, position=empty, velocity=empty,
                    effort=np.asarray(values, dtype=float))
                conn = gauges
            writer.write(conn, int(round(arrival * 1e9)), TS.serialize_cdr(msg, msg.__msgtype__))


def test_the_node_publishes_what_the_offline_paths_compute(tmp_path):
    arm = Arm(tmp_path)
    rng = np.random.default_rng(11)
    cal = read_calibration(arm.calibration)
    sensor = 6   # upper_arm_bend: a link sensor
    bias = 60.0 * cal.sensors[sensor].residual_rms
    messages = []
    with Session('probe_one_estimate') as session, NodeProcess('nodes.estimator', str(
            tmp_path / 'estimator.log'), {'calibration_file': arm.calibration,
                                          'urdf_file': str(ARM_URDF),
                                          'gauge_type': 'joint_state'}) as node:
        node.wait_for_log('wrench ON the tool', STARTUP)
        feed = Feed(session, arm, 'joint_state')
        # Discovered both ways before the first sample: a lost one would leave the node in
        # another state than the replay.
        session.spin_for(1.0)
        tick = 0
        for _ in range(POSES):
            q = CENTRE + rng.uniform(-SPREAD, SPREAD, len(CENTRE))
            push = np.concatenate([rng.uniform(-5, 5, 3), np.zeros(3)])
            for _ in range(HOLD):
                z = np.asarray(arm.gauges(push, q)) + rng.normal(0.0, 0.2 * arm.truth.noise)
                if tick >= FAULT_FROM:
                    z[sensor] += bias
                if tick == BAD_SAMPLE:
                    z[2] = np.nan
                header = time_message(feed.now())
                # The stamp as the node reads it back from the header.
                t = header.sec + header.nanosec * 1e-9
                msg = JointState(name=arm.robot.joint_names, position=list(q),
                                 velocity=[0.0] * len(q))
                msg.header.stamp = header
                feed.js.publish(msg)
                feed.gauges(t, z.tolist())
                messages.append(('joint_state', t, t, q.copy(), np.zeros(len(q))))
                messages.append(('gauge', t, t, z.copy(), None))
                tick += 1
                session.spin_for(1.0 / RATE)
        session.spin_for(1.0)
        published = list(feed.out)
    by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec):
                np.concatenate([force(m), moment(m)]) for m in published}
    # Offline: the stream core fed the same messages (the bad one dropped as the node's
    # reader drops it: a NaN gauge never reaches the stream).
    estimator = WrenchEstimator(arm.robot, cal, moment_about='frame')
    stream = pipeline_of(estimator, cal, arm.robot, 40.0)
    readable = [m for m in messages if not (m[0] == 'gauge' and np.isnan(m[3]).any())]
    replay = replay_messages(stream, readable)
    offline = {}
    for t, w in zip(replay.stamps, replay.wrenches):
        s = stamp_msg(t)
        if np.isfinite(w[0]):
            offline[(s.sec, s.nanosec)] = w
    assert len(by_stamp) == len(offline) > 0.9 * len(readable) / 2
    assert set(by_stamp) == set(offline)
    worst = max(np.abs(by_stamp[k] - offline[k]).max() for k in by_stamp)
    assert worst < ROUNDING
    assert any(cal.sensors[sensor].spec.name in line for line in replay.findings)
    # The same messages recorded as a bag: estimate --bag writes the node's wrenches.
    bag = tmp_path / 'inputs'
    write_bag(bag, messages, arm.robot.joint_names, [s.spec.name for s in cal.sensors])
    out = tmp_path / 'bag.csv'
    assert main(['estimate', '--urdf', str(ARM_URDF), '--calibration', arm.calibration,
                 '--bag', str(bag), '--gauge-type', 'joint_state', '--out', str(out)]) == 0
    table = np.genfromtxt(out, delimiter=',', names=True)
    rows = {}
    for row in table:
        if np.isfinite(row['fx']):
            s = stamp_msg(float(row['stamp']))
            rows[(s.sec, s.nanosec)] = np.array([row[c] for c in ('fx', 'fy', 'fz', 'tx', 'ty',
                                                                  'tz')])
    assert set(rows) == set(by_stamp)
    for k, w in by_stamp.items():
        np.testing.assert_allclose(rows[k], w, rtol=0, atol=ROUNDING)
