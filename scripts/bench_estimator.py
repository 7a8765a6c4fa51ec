#!/usr/bin/env python3
"""
Measure the estimator node over DDS against the floor: a minimal Python relay node.

For each rate, the relay and then the estimator run as their own process (the node under
test), fed joint_states (positions and velocities) and stamped gauges (sensor_msgs/
JointState) by a feeder process; this process receives ee_wrench with default QoS (reliable,
depth 10). The relay has the estimator's subscriptions and QoS and executor, keeps the
joint states and publishes each gauge message back as a WrenchStamped with its stamp. Per
run: delivered fraction (ee_wrench received / gauges sent in the measured window), latency
(gauge stamp -> ee_wrench arrival here: two DDS hops) p50/p99/max, CPU per sample of the
node's process tree, and the estimator/relay ratios. Private ROS domain, loopback discovery,
bounded in time; prints a Markdown table and the load average.

    python scripts/bench_estimator.py [--rates 500 1000 2000 3000] [--seconds 10]
        [--parameter estimator:=consistent ...]

A rate given n times is measured n times in a row (--rates 1000 1000 1000: three runs).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from geometry_msgs.msg import WrenchStamped  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from torque_calib_ros.core.files.calibration_file import write_calibration  # noqa: E402
from torque_calib_ros.core.model.layout import load_layout  # noqa: E402
from torque_calib_ros.core.model.robot import Robot  # noqa: E402
from torque_calib_ros.nodes.plumbing.qos import create_publisher, SUBSCRIPTION_QOS  # noqa: E402
from torque_calib_ros.nodes.plumbing.run import run_node  # noqa: E402
from torque_calib_ros.nodes.plumbing.stamps import stamp_seconds, time_message  # noqa: E402
from torque_calib_ros.sim.truth import (random_positions, random_wrenches,  # noqa: E402
                                        table1_sensors, TruthArm)
from torque_calib_ros.tools.demo.processes import node_environment, private_domain  # noqa: E402

RATES = [500.0, 1000.0, 2000.0, 3000.0]   # Hz
STARTUP_TIMEOUT = 30.0   # s for a node process to come up
DISCOVERY_TIMEOUT = 30.0
DRAIN_TIME = 1.0         # s to collect the last outputs after feeding stops
WARMUP = 2.0             # s fed before measuring (discovery, first-call costs)
TABLE_SIZE = 4000        # samples of the loop the feeder goes round
LOOP_AMPLITUDE = 0.002   # rad per joint
LOOP_RATE = 1000.0       # Hz the table's velocities are for
STOP_TIMEOUT = 10.0
SPIN_STEP = 0.01         # s
MS = 1e3
US = 1e6
DEFAULT_QOS_DEPTH = 10   # what create_subscription(..., 10) means: reliable, keep last 10
READY = 'relay ready'
CLOCK_TICKS = os.sysconf('SC_CLK_TCK')


class Relay(Node):
    """The floor: the estimator's inputs and output, nothing done in between."""

    def __init__(self):
        super().__init__('relay')
        self.exit_code = None
        self.joint_state = None
        self.out = WrenchStamped()
        self.pub = create_publisher(self, WrenchStamped, 'ee_wrench')
        self.create_subscription(JointState, 'joint_states', self._joints, SUBSCRIPTION_QOS)
        self.create_subscription(JointState, 'gauges', self._gauges, SUBSCRIPTION_QOS)
        self.get_logger().info(READY)

    def _joints(self, msg):
        self.joint_state = msg

    def _gauges(self, msg):
        self.out.header.stamp = msg.header.stamp
        self.pub.publish(self.out)


def feed(rate, seconds, table_path):
    """Publish joint states and gauges at `rate`; print the measured window as JSON."""
    with open(table_path, encoding='utf-8') as f:
        table = json.load(f)
    rclpy.init()
    node = Node('bench_feeder')
    joints = node.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
    gauges = node.create_publisher(JointState, 'gauges', qos_profile_sensor_data)
    deadline = time.monotonic() + DISCOVERY_TIMEOUT
    while joints.get_subscription_count() == 0 or gauges.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            raise SystemExit('error: the node under test was not discovered')
        time.sleep(SPIN_STEP)
    js = JointState(name=table['joints'])
    gauge = JointState(name=table['sensors'])
    period = 1.0 / rate
    start = time.perf_counter()
    window = {'sent': 0, 'first': None, 'last': None}
    k = 0
    while True:
        due = start + k * period
        now = time.perf_counter()
        if now - start > WARMUP + seconds:
            break
        if due > now:
            time.sleep(due - now)
        positions, velocities, readings = table['rows'][k % len(table['rows'])]
        stamp_s = time.time()
        stamp = time_message(stamp_s)
        js.header.stamp = gauge.header.stamp = stamp
        js.position, js.velocity = positions, velocities
        gauge.effort = readings
        joints.publish(js)
        gauges.publish(gauge)
        if due - start >= WARMUP:
            window['sent'] += 1
            window['first'] = window['first'] or stamp_seconds(stamp)
            window['last'] = stamp_seconds(stamp)
        k += 1
    print(json.dumps(window), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def process_tree_cpu(pid):
    """User + system CPU seconds of pid and its descendants (the wheels re-execute once)."""
    children, cpu = {}, {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat', encoding='ascii') as f:
                fields = f.read().rsplit(')', 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(entry))
        cpu[int(entry)] = (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        total += cpu.get(p, 0.0)
        todo += children.get(p, [])
    return total


def wait_for_log(path, process, text):
    deadline = time.monotonic() + STARTUP_TIMEOUT
    while time.monotonic() < deadline:
        with open(path, encoding='utf-8', errors='replace') as f:
            if text in f.read():
                return
        if process.poll() is not None:
            break
        time.sleep(0.1)
    with open(path, encoding='utf-8', errors='replace') as f:
        raise SystemExit(f'error: the node under test did not start:\n{f.read()}')


def stop(process):
    process.send_signal(subprocess.signal.SIGINT)
    try:
        process.wait(timeout=STOP_TIMEOUT)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(timeout=STOP_TIMEOUT)


def run(kind, rate, seconds, files, folder, parameters=()):
    """One node under test at one rate -> its figures; parameters: the estimator's more."""
    env = node_environment()
    env['PYTHONPATH'] = os.pathsep.join([REPO, env.get('PYTHONPATH', '')])
    if kind == 'relay':
        command, ready = [sys.executable, os.path.abspath(__file__), '--relay'], READY
    else:
        command = [sys.executable, '-m', 'torque_calib_ros.nodes.estimator', '--ros-args',
                   '-p', f'calibration_file:={files["calibration"]}',
                   '-p', f'urdf_file:={files["urdf"]}', '-p', "gauge_type:='joint_state'"]
        for parameter in parameters:
            command += ['-p', parameter]
        ready = 'wrench ON the tool'
    log_path = os.path.join(folder, f'{kind}_{rate:g}.log')
    context = Context()
    rclpy.init(args=[], context=context)   # not this script's arguments
    node = Node('bench_receiver', context=context)
    received = []
    node.create_subscription(WrenchStamped, 'ee_wrench',
                             lambda m: received.append((time.time(), m.header.stamp)),
                             DEFAULT_QOS_DEPTH)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    with open(log_path, 'wb') as log:
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env)
        feeder = None
        try:
            wait_for_log(log_path, process, ready)
            deadline = time.monotonic() + DISCOVERY_TIMEOUT
            while node.count_publishers('ee_wrench') == 0 and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=SPIN_STEP)
            feeder = subprocess.Popen([sys.executable, os.path.abspath(__file__), '--feed',
                                       str(rate), str(seconds), files['table']],
                                      stdout=subprocess.PIPE, env=env, text=True)
            while feeder.poll() is None and not received:
                executor.spin_once(timeout_sec=SPIN_STEP)
            start = time.monotonic()
            cpu = []
            while feeder.poll() is None:
                if not cpu and time.monotonic() - start >= WARMUP:
                    cpu.append((time.time(), process_tree_cpu(process.pid)))
                executor.spin_once(timeout_sec=SPIN_STEP)
            cpu.append((time.time(), process_tree_cpu(process.pid)))
            drain = time.monotonic() + DRAIN_TIME
            while time.monotonic() < drain:
                executor.spin_once(timeout_sec=SPIN_STEP)
            window = json.loads(feeder.stdout.read())
        finally:
            if feeder is not None and feeder.poll() is None:
                feeder.kill()
            stop(process)
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
    first, last = window['first'], window['last']
    lat = [t - stamp_seconds(s) for t, s in received
           if first <= stamp_seconds(s) <= last]
    (t0, c0), (t1, c1) = cpu
    return {'kind': kind, 'rate': rate, 'sent': window['sent'],
            'delivered': len(lat) / max(window['sent'], 1),
            'p50': np.percentile(lat, 50) * MS if lat else float('nan'),
            'p99': np.percentile(lat, 99) * MS if lat else float('nan'),
            'max': max(lat) * MS if lat else float('nan'),
            # CPU over the measured window (the feed's last stretch included) per sample.
            'cpu': (c1 - c0) / max((t1 - t0) * rate, 1) * US}


def write_inputs(folder):
    """Write the calibration and the feeder's table of (positions, velocities, gauges)."""
    urdf = os.path.join(REPO, 'urdf', 'arm6.urdf')
    robot = Robot.from_file(urdf)
    layout = load_layout(os.path.join(REPO, 'config', 'sensors.yaml'))
    arm = TruthArm(robot, layout, table1_sensors(0.01, np.random.default_rng(0)))
    calibration = os.path.join(folder, 'calibration.yaml')
    write_calibration(calibration, arm.oracle_calibration())
    rng = np.random.default_rng(0)
    # A slow closed loop about a random pose under a constant push: smooth like a real arm
    # (the fault monitor sees no jumps), slow enough that its inertial loads stay below the
    # gauge noise whether the node models them or not. Velocities as at 1 kHz.
    centre = random_positions(robot, 1, rng)[0]
    phase = rng.uniform(0.0, 2.0 * np.pi, len(centre))
    angle = 2.0 * np.pi * np.arange(TABLE_SIZE) / TABLE_SIZE
    poses = centre + LOOP_AMPLITUDE * np.sin(angle[:, None] + phase)
    velocities = (LOOP_AMPLITUDE * 2.0 * np.pi * LOOP_RATE / TABLE_SIZE
                  * np.cos(angle[:, None] + phase))
    wrench = random_wrenches(1, rng)[0]
    rows = [(q.tolist(), v.tolist(), arm.readings(q, wrench_ee=wrench, rng=rng).tolist())
            for q, v in zip(poses, velocities)]
    table = os.path.join(folder, 'table.json')
    with open(table, 'w', encoding='utf-8') as f:
        json.dump({'joints': robot.joint_names, 'sensors': layout.names, 'rows': rows}, f)
    return {'calibration': calibration, 'urdf': urdf, 'table': table}


def report(rows, seconds, loads):
    print(f'estimator vs relay over DDS, {os.cpu_count()} CPUs, {seconds:g} s per run after '
          f'{WARMUP:g} s warm-up; latency = gauge stamp -> ee_wrench arrival (two DDS hops); '
          f'CPU = the node process tree per gauge sample; load average (1 min) at the start '
          f'of each run in the last column')
    print('| rate [Hz] | node | delivered | p50 [ms] | p99 [ms] | max [ms] | CPU/sample [us] '
          '| load |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- |')
    for r, load in zip(rows, loads):
        print(f'| {r["rate"]:g} | {r["kind"]} | {100 * r["delivered"]:.2f} % | {r["p50"]:.2f} '
              f'| {r["p99"]:.2f} | {r["max"]:.2f} | {r["cpu"]:.0f} | {load:.2f} |')
    print()
    print('| rate [Hz] | delivered estimator/relay | p99 estimator - relay [ms] '
          '| CPU estimator/relay |')
    print('| --- | --- | --- | --- |')
    # Each estimator run against the relay's run just before it.
    for r, e in zip(rows[0::2], rows[1::2]):
        print(f'| {e["rate"]:g} | {e["delivered"] / r["delivered"]:.3f} '
              f'| {e["p99"] - r["p99"]:+.2f} | {e["cpu"] / r["cpu"]:.2f} |')


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--rates', type=float, nargs='+', default=RATES)
    parser.add_argument('--seconds', type=float, default=10.0,
                        help='measuring time per run (after a %g s warm-up)' % WARMUP)
    parser.add_argument('--parameter', action='append', default=[], metavar='NAME:=VALUE',
                        help="one more of the estimator's parameters, e.g. "
                        'estimator:=consistent (repeatable)')
    parser.add_argument('--relay', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--feed', nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.relay:
        return run_node(Relay, 'relay', sys.argv[:1])
    if args.feed:
        return feed(float(args.feed[0]), float(args.feed[1]), args.feed[2])
    private_domain()
    rows, loads = [], []
    with tempfile.TemporaryDirectory(prefix='bench_estimator.') as folder:
        files = write_inputs(folder)
        for rate in args.rates:
            for kind in ('relay', 'estimator'):
                loads.append(os.getloadavg()[0])
                rows.append(run(kind, rate, args.seconds, files, folder,
                                args.parameter if kind == 'estimator' else ()))
    report(rows, args.seconds, loads)
    return 0


if __name__ == '__main__':
    sys.exit(main())
