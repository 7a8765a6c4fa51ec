"""
ROS plumbing the three nodes share, as plain classes that need no DDS to test.

Message parsing, matching joints and sensors by name, pairing each gauge sample with the
joint state nearest in time, counting dropped messages, parameter declaration with
descriptors, and where the robot model comes from. Nothing here does math on the robot:
that is the core's job.
"""
import argparse
from dataclasses import dataclass
import math
import os
import signal
import textwrap
from typing import Optional, Tuple

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from builtin_interfaces.msg import Time
import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
import rclpy.exceptions
from rclpy.experimental import EventsExecutor
import rclpy.logging
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
import rclpy.utilities
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from torque_calib_ros.core.errors import InputError

PACKAGE = 'torque_calib_ros'
GAUGE_TYPES = ('array', 'joint_state')
GAUGE_MESSAGE = {'array': Float64MultiArray, 'joint_state': JointState}
# robot_state_publisher serves the URDF this way: a late subscriber still gets it.
ROBOT_DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
ROBOT_DESCRIPTION_TOPIC = 'robot_description'
DIAGNOSTICS_TOPIC = '/diagnostics'
NANOSECONDS = 1_000_000_000
# Joint states kept for pairing: 0.1 s at 500 Hz, 0.05 s at 1 kHz; pairs further apart than
# max_sync_error (default 10 ms) are refused anyway.
PAIRING_CAPACITY = 64
# One warning per kind of dropped message per this many seconds; the count goes on.
WARNING_PERIOD = 2.0
HELP_WIDTH = 99
HELP_INDENT = '      '
# Exit code for a user error at start-up (bad parameter, file, calibration), as the CLI.
EXIT_INPUT_ERROR = 2
# spin_once wakes at least this often to notice a node asking to exit [s].
SPIN_TIMEOUT = 0.1


def bundled_file(*parts):
    """Return a file installed to share/torque_calib_ros, or the source tree's copy of it."""
    try:
        path = os.path.join(get_package_share_directory(PACKAGE), *parts)
        if os.path.exists(path):
            return path
    except (PackageNotFoundError, OSError):
        pass   # not installed, or no ament prefix set up: running from the source tree
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), *parts)


def stamp_seconds(stamp):
    """Return a header stamp in seconds, or None when it is unset (zero)."""
    if stamp.sec == 0 and stamp.nanosec == 0:
        return None
    return stamp.sec + stamp.nanosec * 1e-9


def time_message(seconds):
    ns = int(round(seconds * NANOSECONDS))
    return Time(sec=ns // NANOSECONDS, nanosec=ns % NANOSECONDS)


def clock_seconds(clock):
    return clock.now().nanoseconds * 1e-9


class MessageError(InputError):
    """A message that cannot be used; `kind` groups the reasons for counting and warnings."""

    def __init__(self, kind, text):
        super().__init__(text)
        self.kind = kind


def _check_finite(values, names, what):
    if not all(map(math.isfinite, values)):
        bad = [n for n, v in zip(names, values) if not math.isfinite(v)]
        raise MessageError('non-finite', f'{what} contain NaN or inf ({", ".join(bad)})')


class NameIndex:
    """Positions of wanted names in a message's name list, cached per name list."""

    def __init__(self, wanted, what):
        self.wanted = list(wanted)
        self.what = what
        self._names = None
        self._index = None

    def index(self, names, allow_extra):
        if names != self._names:
            where = {n: k for k, n in enumerate(names)}
            missing = [n for n in self.wanted if n not in where]
            if missing:
                raise MessageError('missing names', f'{self.what} missing: {", ".join(missing)}')
            extra = [n for n in names if n not in set(self.wanted)]
            if extra and not allow_extra:
                raise MessageError('unknown names',
                                   f'unknown {self.what} {", ".join(extra)} '
                                   f'(expected {", ".join(self.wanted)})')
            self._index = [where[n] for n in self.wanted]
            self._names = list(names)
        return self._index


class JointStateReader:
    """Joint positions (and velocities when given) in model order, matched by name."""

    def __init__(self, joint_names, robot=None):
        self.names = NameIndex(joint_names, 'joints')
        self.robot = robot   # when given, positions far outside the URDF limits are refused

    def read(self, msg):
        """-> (positions, velocities or None); extra joints are ignored."""
        if len(msg.position) != len(msg.name):
            raise MessageError('wrong length', f'joint state has {len(msg.name)} names and '
                               f'{len(msg.position)} positions')
        index = self.names.index(list(msg.name), allow_extra=True)
        positions = [msg.position[k] for k in index]
        _check_finite(positions, self.names.wanted, 'joint positions')
        if self.robot is not None:
            try:
                self.robot.check_positions(np.asarray(positions))
            except InputError as e:
                raise MessageError('out of limits', str(e)) from None
        velocities = None
        if len(msg.velocity) == len(msg.name):
            velocities = [msg.velocity[k] for k in index]
            if not all(map(math.isfinite, velocities)):
                velocities = None   # still usable: stillness falls back to position change
        return positions, velocities


class GaugeReader:
    """Gauge readings in the sensor file's order, from either gauge message type."""

    def __init__(self, sensor_names, gauge_type):
        if gauge_type not in GAUGE_TYPES:
            raise InputError(f'gauge_type must be one of {", ".join(GAUGE_TYPES)}, '
                             f'got {gauge_type!r}')
        self.sensor_names = list(sensor_names)
        self.gauge_type = gauge_type
        self.message_type = GAUGE_MESSAGE[gauge_type]
        self.names = NameIndex(sensor_names, 'sensors')
        # Sensors whose readings must be finite: the estimator ignores unidentifiable ones,
        # so a dead gauge sending NaN must not silence the others.
        self.required = list(range(len(self.sensor_names)))

    def read(self, msg):
        """-> (readings, stamp in s or None when the message has none)."""
        if self.gauge_type == 'array':
            readings = list(msg.data)
            if len(readings) != len(self.sensor_names):
                raise MessageError('wrong length', f'expected {len(self.sensor_names)} gauge '
                                   f'readings, got {len(readings)}')
            stamp = None
        else:
            if len(msg.effort) != len(msg.name):
                raise MessageError('wrong length', f'gauge message has {len(msg.name)} names '
                                   f'and {len(msg.effort)} efforts')
            index = self.names.index(list(msg.name), allow_extra=False)
            readings = [msg.effort[k] for k in index]
            stamp = stamp_seconds(msg.header.stamp)
        _check_finite([readings[k] for k in self.required],
                      [self.sensor_names[k] for k in self.required], 'gauge readings')
        return readings, stamp


@dataclass
class JointSample:
    stamp: float          # header stamp, or arrival time when the message had none
    arrival: float        # node clock when it arrived
    positions: list


class PairingBuffer:
    """
    The last joint states, to pair each gauge sample with the one nearest in time.

    Gauge samples with a stamp are compared with joint-state stamps; without one, arrival
    times are compared, so the two clocks are never mixed.
    """

    def __init__(self, max_sync_error, stale_timeout=None, capacity=PAIRING_CAPACITY):
        self.max_sync_error = max_sync_error
        self.stale_timeout = stale_timeout
        self._ring = [None] * capacity
        self._next = 0
        self.latest = None
        self._held = None

    def add(self, sample):
        """Store a joint state; returns the gauge item held for it, if any (see hold)."""
        self._ring[self._next] = sample
        self._next = (self._next + 1) % len(self._ring)
        self.latest = sample
        held, self._held = self._held, None
        return held

    def hold(self, item, gauge_stamp, error):
        """
        Keep one stamped gauge item, newer than every joint state here, for the next one.

        The topics are delivered independently, so the joint state of the same instant may
        still be on its way. True when held (the caller retries it when add() hands it
        back); False when the pairing error stands.
        """
        if (error.kind != 'out of sync' or gauge_stamp is None or self._held is not None
                or gauge_stamp <= self.latest.stamp):
            return False
        self._held = item
        return True

    def pair(self, gauge_stamp, arrival):
        """-> the nearest JointSample; MessageError when there is none close enough."""
        if self.latest is None:
            raise MessageError('no joint state', 'no joint state received yet')
        age = arrival - self.latest.arrival
        if self.stale_timeout is not None and age > self.stale_timeout:
            raise MessageError('stale joint states', f'joint states are stale (last one '
                               f'{age:.3f} s ago, stale_timeout {self.stale_timeout:g} s)')
        use_stamp = gauge_stamp is not None
        t = gauge_stamp if use_stamp else arrival
        best, best_gap = None, math.inf
        # Newest first; joint states come in time order, so once they are older than the
        # best gap allows, none further back can be nearer.
        ring, n = self._ring, len(self._ring)
        for k in range(1, n + 1):
            s = ring[(self._next - k) % n]
            if s is None:
                break
            st = s.stamp if use_stamp else s.arrival
            gap = abs(st - t)
            if gap < best_gap:
                best, best_gap = s, gap
            elif st < t - best_gap:
                break
        if best_gap > self.max_sync_error:
            raise MessageError('out of sync', f'no joint state within max_sync_error '
                               f'{self.max_sync_error:g} s of the gauge sample '
                               f'(nearest {best_gap:.3f} s away)')
        return best


class DropCounter:
    """
    Counts dropped messages by kind; says when a kind is due for a (throttled) warning.

    rclpy throttles per call site, which would let one kind of bad message hide another;
    this throttles per kind instead.
    """

    def __init__(self, period=WARNING_PERIOD):
        self.period = period
        self.counts = {}
        self._last_warned = {}

    def drop(self, kind, now):
        """Count one drop; True when this kind has not been warned about for `period`."""
        self.counts[kind] = self.counts.get(kind, 0) + 1
        last = self._last_warned.get(kind)
        if last is not None and now - last < self.period:
            return False
        self._last_warned[kind] = now
        return True

    def total(self):
        return sum(self.counts.values())


@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter: what it is, its range, and whether it can change at run time."""

    name: str
    default: object
    description: str
    read_only: bool = True
    limits: Optional[Tuple[float, float]] = None   # inclusive range of a number
    constraints: str = ''

    def descriptor(self):
        d = ParameterDescriptor(name=self.name, description=self.description,
                                read_only=self.read_only,
                                additional_constraints=self.constraints)
        if self.limits is not None:
            lo, hi = self.limits
            if isinstance(self.default, int) and not isinstance(self.default, bool):
                d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
            else:
                d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                             to_value=float(hi), step=0.0)]
        return d

    def help_line(self):
        text = f'  {self.name} (default {self.default!r}'
        if self.limits is not None:
            text += f', range {self.limits[0]}..{self.limits[1]}'
        text += ', read only)' if self.read_only else ', changeable at run time)'
        about = f'{self.description} {self.constraints}'.strip()
        wrapped = textwrap.fill(about, HELP_WIDTH, initial_indent=HELP_INDENT,
                                subsequent_indent=HELP_INDENT)
        return f'{text}\n{wrapped}'


def declare_parameters(node, specs):
    """Declare all; a wrong type or an out-of-range value becomes one InputError line."""
    values = {}
    for spec in specs:
        try:
            values[spec.name] = node.declare_parameter(
                spec.name, spec.default, spec.descriptor()).value
        except (rclpy.exceptions.InvalidParameterTypeException,
                rclpy.exceptions.InvalidParameterValueException) as e:
            first = str(e).strip().splitlines()[0]
            raise InputError(f'parameter {spec.name}: {first} (default {spec.default!r})') \
                from None
    return values


def parameters_help(specs):
    return 'parameters (set with --ros-args -p name:=value):\n' + '\n'.join(
        s.help_line() for s in specs)


ROBOT_SOURCE_PARAMETERS = (
    ParameterSpec('robot_description', '', 'URDF XML of the robot. When it and urdf_file are '
                  'empty, the URDF is taken from the robot_description topic '
                  '(std_msgs/String, transient local, as robot_state_publisher serves it).'),
    ParameterSpec('urdf_file', '', 'path of the robot URDF, used when robot_description is '
                  'empty.'),
)

SYNC_PARAMETERS = (
    ParameterSpec('gauge_type', 'array', 'gauge message type on topic gauges: array = '
                  'std_msgs/Float64MultiArray in the sensor order; joint_state = '
                  'sensor_msgs/JointState with effort[k] for sensor name[k] (its header stamp '
                  'is used for pairing).', constraints='One of: array, joint_state.'),
    ParameterSpec('max_sync_error', 0.01, 'gauge samples further than this from the nearest '
                  'joint state are not used [s].', limits=(1e-6, 10.0)),
)


def urdf_from_parameters(robot_description, urdf_file):
    """Return the URDF text the parameters give, or None when the topic has to give it."""
    if robot_description and urdf_file:
        raise InputError('set robot_description or urdf_file, not both')
    if robot_description:
        return robot_description
    if urdf_file:
        try:
            with open(urdf_file, 'r', encoding='utf-8') as f:
                return f.read()
        except OSError as e:
            raise InputError(f'cannot read urdf_file {urdf_file}: {e.strerror}') from None
    return None


class RobotDescription:
    """
    The URDF from the parameters, else the first one on the robot_description topic.

    `start(urdf)` builds the node's robot; an InputError from it at start-up propagates, and
    from the topic it makes the node fail (node.fail). A later, different URDF is ignored:
    samples and calibrations belong to the model the node started with.
    """

    def __init__(self, node, robot_description, urdf_file, start):
        self.node = node
        self._start = start
        self.urdf = urdf_from_parameters(robot_description, urdf_file)
        if self.urdf is not None:
            start(self.urdf)
            return
        node.get_logger().info('waiting for the URDF on topic robot_description')
        self._subscription = node.create_subscription(
            String, ROBOT_DESCRIPTION_TOPIC, self._received, ROBOT_DESCRIPTION_QOS)

    def _received(self, msg):
        if self.urdf is None:
            try:
                self._start(msg.data)
            except InputError as e:
                self.node.fail(f'robot_description topic: {e}')
                return
            self.urdf = msg.data
        elif msg.data != self.urdf:
            self.node.get_logger().warning(
                'robot_description changed; still using the first one (restart the node to '
                'use the new one)')


def parse_help(prog, description, specs, argv):
    """--help over the non-ROS arguments: prints the parameters, exits 0 before any DDS."""
    parser = argparse.ArgumentParser(prog=prog, description=description,
                                     epilog=parameters_help(specs),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    try:
        own = rclpy.utilities.remove_ros_args(argv)[1:]
    except RuntimeError as e:   # rclpy's RCLInvalidROSArgsError: a malformed --ros-args
        parser.error(str(e).splitlines()[0])
    parser.parse_args(own)


def run_node(make_node, name, argv):
    """
    Run a node's main(): spin until SIGINT/SIGTERM or until the node sets exit_code.

    User errors at start-up are one fatal log line and exit code 2. The C++ events executor
    has about half the per-message overhead of the SingleThreadedExecutor, which fell behind
    at 1 kHz (scripts/bench_estimator.py). It runs callbacks inside C++, where a
    KeyboardInterrupt would be caught and logged as a failed callback, so the signals only
    set a flag that ends the spin loop (checked at least every SPIN_TIMEOUT).
    """
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    node = None
    try:
        node = make_node()
        executor = EventsExecutor()
        executor.add_node(node)
        while not stop and node.exit_code is None:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        return node.exit_code or 0
    except InputError as e:
        rclpy.logging.get_logger(name).fatal(str(e))
        return EXIT_INPUT_ERROR
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


class PairedInputs:
    """
    The joint-state side of gauge / joint-state pairing, shared by calibrate and estimator.

    The node sets `joints` (JointStateReader), `pairing` (PairingBuffer) and `drops`
    (DropCounter), and defines `_use_gauge(*held, may_hold)`, which pairs one gauge
    message; a gauge message held for a joint state that had not arrived yet is retried
    here when it does.
    """

    def _drop(self, error, now, what):
        kind = f'{what}: {error.kind}'
        if self.drops.drop(kind, now):
            self.get_logger().warning(f'dropped {what}: {error} '
                                      f'({self.drops.counts[kind]} so far)')

    def _joint_state_read(self, now, positions, velocities):
        """Override to see every valid joint state (the calibrate node's still detection)."""

    def _on_joint_state(self, msg):
        now = clock_seconds(self.get_clock())
        try:
            positions, velocities = self.joints.read(msg)
        except MessageError as e:
            self._drop(e, now, 'joint state')
            return
        self._joint_state_read(now, positions, velocities)
        stamp = stamp_seconds(msg.header.stamp)
        held = self.pairing.add(JointSample(now if stamp is None else stamp, now, positions))
        if held is not None:
            self._use_gauge(*held, may_hold=False)
