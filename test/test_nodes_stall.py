"""
No loss from jitter: the estimator's executor thread stalls for 20 ms, fed at 1 kHz.

Counted by the node itself (its diagnostics): every gauge sample sent must have been
published as a wrench, none dropped. Counts only, no timing thresholds.
"""
import subprocess
import sys
import threading
import time

from conftest import ARM_URDF, SENSORS
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from sensor_msgs.msg import JointState

from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes.estimator import DIAGNOSTICS_PERIOD
from torque_calib_ros.nodes.plumbing.diagnostics import DIAGNOSTICS_QOS_DEPTH, DIAGNOSTICS_TOPIC
from torque_calib_ros.nodes.plumbing.qos import SUBSCRIPTION_QOS
from torque_calib_ros.nodes.plumbing.stamps import stamp_seconds, time_message
from torque_calib_ros.sim.truth import table1_sensors, TruthArm
from torque_calib_ros.tools.demo.processes import node_environment, Session, STOP_TIMEOUT

pytestmark = pytest.mark.ros

RATE = 1000.0      # Hz
SAMPLES = 200      # 0.2 s of gauges: fewer than the subscription depth
WARMUP_SAMPLES = 20
STALL = 0.02       # s the executor thread is held
STALL_EVERY = 0.04  # s
STARTUP = 30.0     # s
DRAIN = 10.0       # s for the node's report after the feed
REPORT_PERIOD = DIAGNOSTICS_PERIOD
POSE = [0.3, -1.2, 1.4, -0.9, 1.1, 0.4]
# The estimator as its entry point runs it, plus a timer on the same executor that holds
# the thread as a garbage collection or a busy neighbour would; it says so in the log.
STALLED_ESTIMATOR = f"""
import sys, time
from torque_calib_ros.nodes.estimator import EstimatorNode, NAME
from torque_calib_ros.nodes.plumbing.run import run_node

def stall():
    time.sleep({STALL})
    print('stalled', flush=True)

def make_node():
    node = EstimatorNode()
    node.create_timer({STALL_EVERY}, stall)
    return node

sys.exit(run_node(make_node, NAME, sys.argv))
"""


def report_after(session, reports, t):
    """Return the counts of the first report stamped a full period after t (all before t)."""
    def report():
        return next((r for r in reports if stamp_seconds(r.header.stamp) > t + REPORT_PERIOD),
                    None)
    session.spin_until(lambda: report() is not None, DRAIN, 'a report')
    values = {kv.key: kv.value for s in report().status if s.name.endswith('external wrench')
              for kv in s.values}
    return {'published': int(values['published']), 'dropped': int(values['dropped'])}


def feed(joints, gauges, robot, layout, readings, sent, count):
    start = time.perf_counter()
    for k in range(count):
        due = start + k / RATE
        if due > time.perf_counter():
            time.sleep(due - time.perf_counter())
        stamp = time_message(time.time())
        js = JointState(name=robot.joint_names, position=POSE)
        js.header.stamp = stamp
        joints.publish(js)
        msg = JointState(name=layout.names, effort=readings)
        msg.header.stamp = stamp
        gauges.publish(msg)
        sent.append(stamp)


def test_a_20ms_stall_at_1khz_loses_no_sample(tmp_path):
    robot = Robot.from_file(ARM_URDF)
    layout = load_layout(SENSORS)
    arm = TruthArm(robot, layout, table1_sensors(0.01, np.random.default_rng(3)))
    calibration = tmp_path / 'oracle.yaml'
    write_calibration(str(calibration), arm.oracle_calibration())
    readings = arm.readings(np.array(POSE), wrench_ee=np.array([1.0, 0, 0, 0, 0, 0])).tolist()
    log_path = tmp_path / 'estimator.log'
    with Session('stall_probe') as session, open(log_path, 'wb') as log:
        reports = []
        session.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, reports.append,
                                         DIAGNOSTICS_QOS_DEPTH)
        process = subprocess.Popen(
            [sys.executable, '-c', STALLED_ESTIMATOR, '--ros-args',
             '-p', f'calibration_file:={calibration}', '-p', f'urdf_file:={ARM_URDF}',
             '-p', "gauge_type:='joint_state'"],
            stdout=log, stderr=subprocess.STDOUT, env=node_environment(), cwd=tmp_path)
        try:
            session.spin_until(lambda: 'wrench ON the tool' in log_path.read_text()
                               or process.poll() is not None, STARTUP, 'the estimator')
            # As deep as the node's queue: a shallow writer history loses samples on this
            # side when its sending thread is starved (the default publication is async).
            joints = session.node.create_publisher(JointState, 'joint_states', SUBSCRIPTION_QOS)
            gauges = session.node.create_publisher(JointState, 'gauges', SUBSCRIPTION_QOS)
            session.spin_until(lambda: joints.get_subscription_count() > 0
                               and gauges.get_subscription_count() > 0, STARTUP, 'discovery')
            # Until a wrench comes back: a reader drops samples of a writer it has not
            # matched yet, and matching is not symmetric.
            outputs = []
            session.node.create_subscription(WrenchStamped, 'ee_wrench', outputs.append,
                                             SUBSCRIPTION_QOS)

            def answered():
                feed(joints, gauges, robot, layout, readings, [], WARMUP_SAMPLES)
                session.spin_for(REPORT_PERIOD / 10)
                return bool(outputs)
            session.spin_until(answered, STARTUP, 'a first wrench')
            base = report_after(session, reports, time.time())
            before = log_path.read_text().count('stalled')
            sent = []
            feeder = threading.Thread(target=feed, args=(joints, gauges, robot, layout,
                                                         readings, sent, SAMPLES))
            feeder.start()
            session.spin_until(lambda: not feeder.is_alive(), DRAIN + SAMPLES / RATE,
                               'the feed')
            last = report_after(session, reports, time.time())
            stalls = log_path.read_text().count('stalled') - before
        finally:
            process.send_signal(subprocess.signal.SIGINT)
            try:
                process.wait(timeout=STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                process.kill()
    assert stalls >= 3, log_path.read_text()   # while the samples came or queued
    assert len(sent) == SAMPLES
    assert (last['published'] - base['published'], last['dropped'] - base['dropped']) == (
        SAMPLES, 0), (base, last)
