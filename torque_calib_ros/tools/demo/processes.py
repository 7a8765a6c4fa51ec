"""
Run the nodes as processes and talk to them from this one: for the demo and DDS tests.

Every wait is bounded: a condition is awaited by spinning with a deadline, never by a bare
sleep. Node processes are stopped (SIGINT, then SIGKILL) when their context ends.
"""
import fcntl
import os
import pathlib
import re
import signal
import subprocess
import sys
import tempfile
import time

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

# The directory holding the torque_calib_ros package, so `python -m` finds it in a child
# whether it is installed or run from the source tree.
# The folder that holds the package: torque_calib_ros/tools/demo/ is three levels in.
PACKAGE_PARENT = str(pathlib.Path(__file__).resolve().parents[3])
# ROS_DOMAIN_ID 1..101 (0 is everyone's default).
DOMAIN_COUNT = 101
# A node process gets this long to exit after SIGINT before it is killed [s].
STOP_TIMEOUT = 10.0
POLL_STEP = 0.05   # s


# scripts/test takes the same lock files, so a demo and a test run never share a domain.
DOMAIN_LOCK = os.path.join(tempfile.gettempdir(), 'torque_calib_ros.ros_domain_{}.lock')


class Timeout(Exception):
    """A bounded wait ran out; the message says what was awaited."""


def private_domain():
    """
    Keep this run's DDS traffic to itself and to loopback.

    A ROS_DOMAIN_ID already set (scripts/test holds a lock on the one it picks) is kept;
    otherwise one is derived from the process id.
    """
    os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % DOMAIN_COUNT + 1))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    return int(os.environ['ROS_DOMAIN_ID'])


def claim_domain():
    """
    Pick a ROS domain that no other run holds and hold it: -> (domain id, lock file).

    The domain stays ours while the returned file is open.
    """
    start = os.getpid() % DOMAIN_COUNT
    for i in range(DOMAIN_COUNT):
        domain = (start + i) % DOMAIN_COUNT + 1
        lock = open(DOMAIN_LOCK.format(domain), 'a')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        return domain, lock
    raise Timeout(f'every ROS domain 1..{DOMAIN_COUNT} is held by another run')


def node_environment():
    private_domain()
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (PACKAGE_PARENT, env.get('PYTHONPATH')) if p)
    env['PYTHONUNBUFFERED'] = '1'
    # Unbuffered, uncoloured log lines, so wait_for_log sees each one as it is written.
    env['RCUTILS_LOGGING_BUFFERED_STREAM'] = '0'
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    return env


def format_parameter(value):
    """Write a Python value as a --ros-args -p value (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(format_parameter(v) for v in value) + ']'
    if isinstance(value, str):
        return "'" + value + "'"   # a string even if it looks like a number, or is empty
    return repr(value)


class NodeProcess:
    """`python -m torque_calib_ros.<module> --ros-args ...` with its output in a log file."""

    def __init__(self, module, log_path, parameters=None, ros_args=(), args=()):
        self.name = module
        self.log_path = log_path
        command = [sys.executable, '-m', f'torque_calib_ros.{module}', *args]
        if parameters or ros_args:
            command.append('--ros-args')
            for name, value in (parameters or {}).items():
                command += ['-p', f'{name}:={format_parameter(value)}']
            command += list(ros_args)
        self.command = command
        self._log = open(log_path, 'ab')
        self.process = subprocess.Popen(command, stdout=self._log, stderr=subprocess.STDOUT,
                                        env=node_environment(), cwd=os.path.dirname(log_path))

    def log(self):
        with open(self.log_path, 'r', encoding='utf-8', errors='replace') as f:
            return f.read()

    def wait_for_log(self, pattern, timeout, count=1):
        """Wait until `pattern` (a regex) has been logged `count` times; returns the matches."""
        deadline = time.monotonic() + timeout
        while True:
            found = re.findall(pattern, self.log())
            if len(found) >= count:
                return found
            if self.process.poll() is not None:
                raise Timeout(f'{self.name} exited with code {self.process.returncode} before '
                              f'logging {pattern!r} (log: {self.log_path})')
            if time.monotonic() > deadline:
                raise Timeout(f'{self.name} did not log {pattern!r} within {timeout:g} s '
                              f'(log: {self.log_path})')
            time.sleep(POLL_STEP)

    def alive(self):
        return self.process.poll() is None

    def wait(self, timeout):
        try:
            return self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise Timeout(f'{self.name} still running after {timeout:g} s') from None

    def stop(self, sig=signal.SIGINT):
        """Stop it (SIGINT, SIGKILL if it lingers); returns its exit code."""
        if self.process.poll() is None:
            self.process.send_signal(sig)
            try:
                self.process.wait(timeout=STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=STOP_TIMEOUT)
        self._log.close()
        return self.process.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


class Session:
    """An rclpy node in this process, with its own Context and executor."""

    def __init__(self, name, namespace=''):
        private_domain()
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node(name, namespace=namespace, context=self.context)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout, what):
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise Timeout(f'timed out after {timeout:g} s waiting for {what}')
            self.executor.spin_once(timeout_sec=POLL_STEP)

    def spin_for(self, duration):
        """Process callbacks for `duration` seconds (to collect what arrives meanwhile)."""
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(POLL_STEP, deadline - time.monotonic()))

    def call(self, client, request, timeout):
        """Call a service and wait (bounded) for its answer."""
        self.spin_until(client.service_is_ready, timeout, f'service {client.srv_name}')
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f'an answer from {client.srv_name}')
        return future.result()

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
