"""
wrench_listener: two everyday ee_wrench subscribers in their own process, counting by stamp.

One with the default QoS (`create_subscription(WrenchStamped, 'ee_wrench', cb, 10)`:
reliable, as RViz and most controllers) and one best effort (the sensor-data profile).
On SIGINT it writes the stamps each one received to --out (JSON) and exits: harness/real_arm.py
compares them with what the estimator published.
"""
import argparse
import json
import signal
import sys

from geometry_msgs.msg import WrenchStamped
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions

from torque_calib_ros.core.files.atomic import write_atomic

READY = 'listening'
SPIN_TIMEOUT = 0.1   # s between checks for a stop signal


def main(argv=None):
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(prog='wrench_listener', description=__doc__.splitlines()[1])
    parser.add_argument('--out', required=True, help='JSON file of the stamps received')
    args = parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    signal.signal(signal.SIGINT, lambda signum, frame: stop.append(signum))
    node = rclpy.create_node('wrench_listener')
    heard = {'default': [], 'best_effort': []}
    node.create_subscription(WrenchStamped, 'ee_wrench', lambda m: heard['default'].append(
        (m.header.stamp.sec, m.header.stamp.nanosec)), 10)
    node.create_subscription(WrenchStamped, 'ee_wrench', lambda m: heard['best_effort'].append(
        (m.header.stamp.sec, m.header.stamp.nanosec)), qos_profile_sensor_data)
    executor = EventsExecutor()
    executor.add_node(node)
    node.get_logger().info(READY)
    try:
        while not stop:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
    finally:
        write_atomic(args.out, json.dumps(heard))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
