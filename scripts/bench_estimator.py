#!/usr/bin/env python3
"""
Measure the estimator node over DDS: achieved output rate and latency at given gauge rates.

Starts the estimator as its own process (private ROS domain, loopback discovery), feeds it
joint_states and stamped gauges (sensor_msgs/JointState) from a thread of this process at
each rate, and times every ee_wrench from the gauge stamp to its arrival here (so latency
includes both DDS hops). Bounded in time; prints a table.

    python scripts/bench_estimator.py [--rates 500 1000] [--seconds 10]
"""
import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from torque_calib_ros.core.calibration_file import write_calibration  # noqa: E402
from torque_calib_ros.core.layout import load_layout  # noqa: E402
from torque_calib_ros.core.robot import Robot  # noqa: E402
from torque_calib_ros.nodes.diagnostics import DIAGNOSTICS_TOPIC  # noqa: E402
from torque_calib_ros.nodes.stamps import time_message  # noqa: E402
from torque_calib_ros.sim.truth import (random_positions, random_wrenches,  # noqa: E402
                                        table1_sensors, TruthArm)

DOMAIN_COUNT = 101
STARTUP_TIMEOUT = 30.0   # s for the estimator process to come up
DRAIN_TIME = 0.5         # s to collect the last outputs after feeding stops
WARMUP = 1.0             # s fed before measuring (discovery, first-call costs)
TABLE_SIZE = 200         # distinct (pose, wrench) inputs cycled through
STOP_TIMEOUT = 10.0
MS = 1e3
DIAGNOSTICS_DEPTH = 10


def percentile(values, q):
    return float(np.percentile(values, q)) if values else float('nan')


class Bench:

    def __init__(self, context, robot, layout, arm):
        self.node = Node('bench_estimator', context=context)
        self.joint_pub = self.node.create_publisher(JointState, 'joint_states',
                                                    qos_profile_sensor_data)
        self.gauge_pub = self.node.create_publisher(JointState, 'gauges',
                                                    qos_profile_sensor_data)
        self.node.create_subscription(WrenchStamped, 'ee_wrench', self._received,
                                      qos_profile_sensor_data)
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                      self._diagnostics, DIAGNOSTICS_DEPTH)
        self.published_rates = []
        rng = np.random.default_rng(0)
        poses = random_positions(robot, TABLE_SIZE, rng)
        wrenches = random_wrenches(TABLE_SIZE, rng)
        self.table = [(q.tolist(), arm.readings(q, wrench_ee=w, rng=rng).tolist())
                      for q, w in zip(poses, wrenches)]
        self.joint_names, self.sensor_names = robot.joint_names, layout.names
        self.latencies = []
        self.measuring = False

    def _received(self, msg):
        if self.measuring:
            sent = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            self.latencies.append(time.time() - sent)

    def _diagnostics(self, msg):
        """Keep the estimator's own output rate over its last second (while measuring)."""
        if self.measuring:
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                self.published_rates.append(float(values['rate_hz']))

    def feed(self, rate, seconds, stop):
        """Publish at `rate` until `seconds` have passed; returns gauges sent while measuring."""
        period = 1.0 / rate
        start = time.perf_counter()
        sent = 0
        k = 0
        while not stop.is_set():
            due = start + k * period
            now = time.perf_counter()
            if now - start > WARMUP + seconds:
                break
            if due > now:
                time.sleep(due - now)
            self.measuring = time.perf_counter() - start >= WARMUP
            positions, readings = self.table[k % TABLE_SIZE]
            stamp = time_message(time.time())
            js = JointState(name=self.joint_names, position=positions)
            js.header.stamp = stamp
            self.joint_pub.publish(js)
            gauges = JointState(name=self.sensor_names, effort=readings)
            gauges.header.stamp = stamp
            self.gauge_pub.publish(gauges)
            sent += self.measuring
            k += 1
        return sent


def start_estimator(calibration, urdf, log):
    command = [sys.executable, '-m', 'torque_calib_ros.nodes.estimator', '--ros-args',
               '-p', f'calibration_file:={calibration}', '-p', f'urdf_file:={urdf}',
               '-p', "gauge_type:='joint_state'"]
    env = dict(os.environ, PYTHONPATH=REPO, PYTHONUNBUFFERED='1',
               RCUTILS_LOGGING_BUFFERED_STREAM='0')
    return subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env)


def wait_for_start(path, process):
    deadline = time.monotonic() + STARTUP_TIMEOUT
    while time.monotonic() < deadline:
        with open(path, encoding='utf-8', errors='replace') as f:
            if 'wrench ON the tool' in f.read():
                return
        if process.poll() is not None:
            break
        time.sleep(0.1)
    with open(path, encoding='utf-8', errors='replace') as f:
        raise SystemExit(f'error: the estimator did not start:\n{f.read()}')


def run(rate, seconds, calibration, urdf, folder, robot, layout, arm):
    log_path = os.path.join(folder, f'estimator_{rate:g}.log')
    context = Context()
    rclpy.init(context=context)
    with open(log_path, 'wb') as log:
        process = start_estimator(calibration, urdf, log)
        try:
            wait_for_start(log_path, process)
            bench = Bench(context, robot, layout, arm)
            # The C++ events executor keeps this process's own overhead low, so what is
            # measured is the estimator.
            executor = EventsExecutor(context=context)
            executor.add_node(bench.node)
            stop = threading.Event()
            result = {}
            feeder = threading.Thread(
                target=lambda: result.update(sent=bench.feed(rate, seconds, stop)))
            feeder.start()
            try:
                deadline = time.monotonic() + WARMUP + seconds + DRAIN_TIME
                while time.monotonic() < deadline:
                    executor.spin_once(timeout_sec=0.01)
            finally:
                stop.set()
                feeder.join(timeout=STOP_TIMEOUT)
            bench.node.destroy_node()
            executor.shutdown()
        finally:
            process.send_signal(subprocess.signal.SIGINT)
            try:
                process.wait(timeout=STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                process.kill()
            rclpy.try_shutdown(context=context)
    lat = bench.latencies
    # The first report covers a second that began before measuring.
    published = bench.published_rates[1:]
    return {'rate': rate, 'sent': result.get('sent', 0) / seconds,
            'published': float(np.mean(published)) if published else float('nan'),
            'received': len(lat) / seconds, 'p50': percentile(lat, 50) * MS,
            'p99': percentile(lat, 99) * MS, 'max': (max(lat) if lat else float('nan')) * MS}


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--rates', type=float, nargs='+', default=[500.0, 1000.0])
    parser.add_argument('--seconds', type=float, default=10.0,
                        help='measuring time per rate (after a %g s warm-up)' % WARMUP)
    args = parser.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % DOMAIN_COUNT + 1))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    urdf = os.path.join(REPO, 'urdf', 'arm6.urdf')
    robot = Robot.from_file(urdf)
    layout = load_layout(os.path.join(REPO, 'config', 'sensors.yaml'))
    arm = TruthArm(robot, layout, table1_sensors(0.01, np.random.default_rng(0)))
    with tempfile.TemporaryDirectory(prefix='bench_estimator.') as folder:
        calibration = os.path.join(folder, 'calibration.yaml')
        write_calibration(calibration, arm.oracle_calibration())
        rows = [run(rate, args.seconds, calibration, urdf, folder, robot, layout, arm)
                for rate in args.rates]
    print(f'estimator over DDS, {os.cpu_count()} CPUs, {args.seconds:g} s per rate, '
          'latency = gauge stamp -> ee_wrench arrival (two DDS hops)')
    print('| gauge rate [Hz] | gauges sent [msg/s] | published (estimator diagnostics) '
          '[msg/s] | ee_wrench received here [msg/s] | latency p50 [ms] | p99 [ms] | '
          'max [ms] |')
    print('| --- | --- | --- | --- | --- | --- | --- |')
    for r in rows:
        print(f'| {r["rate"]:g} | {r["sent"]:.1f} | {r["published"]:.1f} | '
              f'{r["received"]:.1f} | {r["p50"]:.2f} | {r["p99"]:.2f} | {r["max"]:.2f} |')
    lost = [r for r in rows if r['received'] < 0.99 * r['sent']]
    return 1 if lost else 0


if __name__ == '__main__':
    sys.exit(main())
