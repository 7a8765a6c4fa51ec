"""
/joint_states as real drivers send it, over DDS at 500 Hz: the estimator node stays right.

A moving arm with measured velocities (test/user_inputs.py smooth_run) played into the
estimator node with its default parameters, received on a default-QoS subscription: clean,
then one joint state in 100 without velocities, one in 50 whose stamp repeats the last, and
a gripper publishing its own joint (no velocities) at 50 Hz beside the arm's driver. Each
gives at most 1.25x the clean force error with at least 90 % of the samples published (the
issue's figures on main: 1,151 N and 5.3x). The three at once, recorded as a bag, give
`estimate --bag` the node's wrenches. The same through the pipeline without DDS:
test_joint_streams.py.
"""
from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY
from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from sensor_msgs.msg import JointState
from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes.plumbing.qos import PUBLISHER_QOS
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, time_message
from torque_calib_ros.sim.truth import table1_sensors, TruthArm
from torque_calib_ros.tools.cli import main
from torque_calib_ros.tools.demo.processes import NodeProcess, Session
from user_inputs import driver_messages, smooth_run

pytestmark = pytest.mark.ros

RATE = 500.0
SECONDS = 2.0
STARTUP = 60.0
PAUSE = 1.0          # s between the runs: a gap, so each starts a segment of its own
WORSE = 1.25
FAULTS = {'no velocities in 1 of 100': {'no_velocity_every': 100},
          'stamp repeated in 1 of 50': {'repeat_stamp_every': 50},
          'a gripper publisher at 50 Hz': {'gripper_rate': 50.0},
          'all three': {'no_velocity_every': 100, 'repeat_stamp_every': 50,
                        'gripper_rate': 50.0}}
ROUNDING = 1e-9    # N: the node's wrench and estimate --bag's of the same messages


def key(stamp):
    return stamp.sec, stamp.nanosec


def play(session, publishers, stream, messages, layout, received, sent):
    """Publish the messages at their stamps' pace, into `sent`; -> {stamp key: true force}."""
    joints, gauges = publishers
    clock = session.node.get_clock()
    base = clock_seconds(clock)
    truth = {}
    start = base
    for kind, t, payload in messages:
        header = time_message(base + t)
        if kind == 'joint_state':
            msg = JointState(name=payload.name, position=[float(x) for x in payload.position],
                             velocity=[float(x) for x in payload.velocity])
            msg.header.stamp = header
            joints.publish(msg)
            sent.append(('joint_state', header, msg))
            continue
        k = int(round(t * RATE))
        truth[key(header)] = stream.wrenches[k, :3]
        msg = JointState(name=layout.names, effort=[float(x) for x in payload])
        msg.header.stamp = header
        gauges.publish(msg)
        sent.append(('gauge', header, msg))
        # Keep to the stamps' pace: the node's stale_timeout is of its own clock.
        lag = start + t + 1.0 / RATE - clock_seconds(clock)
        if lag > 0:
            session.spin_for(lag)
    session.spin_for(PAUSE)
    return truth


def error_of(truth, received):
    """Force RMS [N] of the wrenches received for these ticks, and the share received."""
    heard = [k for k in truth if k in received]
    errors = np.array([received[k] - truth[k] for k in heard])
    return float(np.sqrt(np.mean(errors**2))), len(heard) / len(truth)


def test_what_drivers_send_over_dds(tmp_path):
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    layout = load_layout(SENSORS)
    arm = TruthArm(robot, layout, table1_sensors(0.01, np.random.default_rng(3)))
    calibration = tmp_path / 'oracle.yaml'
    write_calibration(calibration, arm.oracle_calibration())
    stream = smooth_run(arm, SECONDS, RATE, np.random.default_rng(31), 1.0)
    received = {}
    results = {}
    with Session('probe_joint_streams') as session, NodeProcess(
            'nodes.estimator', str(tmp_path / 'estimator.log'),
            {'calibration_file': str(calibration), 'urdf_file': str(ARM_URDF),
             'gauge_type': 'joint_state'}) as node:
        node.wait_for_log('wrench ON the tool', STARTUP)
        publishers = (session.node.create_publisher(JointState, 'joint_states', PUBLISHER_QOS),
                      session.node.create_publisher(JointState, 'gauges', PUBLISHER_QOS))

        def heard(msg):
            received[key(msg.header.stamp)] = np.array([msg.wrench.force.x, msg.wrench.force.y,
                                                        msg.wrench.force.z])
        session.node.create_subscription(WrenchStamped, 'ee_wrench', heard, 10)
        session.spin_until(lambda: all(p.get_subscription_count() for p in publishers)
                           and session.node.count_publishers('ee_wrench') > 0, 10.0,
                           'discovery')
        session.spin_for(1.0)
        for name, fault in [('clean', {})] + list(FAULTS.items()):
            sent = []
            truth = play(session, publishers, stream,
                         driver_messages(stream, robot.joint_names, **fault), layout, received,
                         sent)
            results[name] = error_of(truth, received)
        assert node.alive()
    print({k: (round(r, 4), round(s, 4)) for k, (r, s) in results.items()})
    clean, clean_share = results['clean']
    assert clean < 0.3 and clean_share > 0.95, results
    for name in FAULTS:
        rms, share = results[name]
        assert rms <= WORSE * clean and share >= 0.9, (name, results)
    # The last run's messages as a bag: estimate --bag merges and drops as the node did.
    write_bag(tmp_path / 'inputs', sent)
    out = tmp_path / 'bag.csv'
    assert main(['estimate', '--urdf', str(ARM_URDF), '--calibration', str(calibration),
                 '--bag', str(tmp_path / 'inputs'), '--gauge-type', 'joint_state',
                 '--out', str(out)]) == 0
    table = np.genfromtxt(out, delimiter=',', names=True)
    offline = {key(time_message(float(r['stamp']))): np.array([r['fx'], r['fy'], r['fz']])
               for r in table if np.isfinite(r['fx'])}
    common = [k for k in truth if k in offline and k in received]
    assert len(common) >= 0.9 * len(truth)
    agree = [np.abs(offline[k] - received[k]).max() < ROUNDING for k in common]
    assert np.mean(agree) > 0.99, np.mean(agree)


def write_bag(path, sent):
    """Write the messages as a recorder does (mcap), received when they were sent."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    empty = np.array([], dtype=float)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        topics = {kind: writer.add_connection(topic, 'sensor_msgs/msg/JointState',
                                              typestore=store)
                  for kind, topic in (('joint_state', '/joint_states'), ('gauge', '/gauges'))}
        for kind, header, msg in sent:
            stamp = types['builtin_interfaces/msg/Time'](sec=header.sec,
                                                         nanosec=header.nanosec)
            out = types['sensor_msgs/msg/JointState'](
                header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=''),
                name=list(msg.name), position=np.asarray(msg.position, dtype=float),
                velocity=np.asarray(msg.velocity, dtype=float) if len(msg.velocity) else empty,
                effort=np.asarray(msg.effort, dtype=float) if len(msg.effort) else empty)
            writer.write(topics[kind], header.sec * 10**9 + header.nanosec,
                         store.serialize_cdr(out, out.__msgtype__))
