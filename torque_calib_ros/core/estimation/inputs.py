"""
The inputs as their topics carry them: the gauge types, and messages read into arrays.

Joint states and gauge messages into arrays in model order, or a reason why not (matching
names, checking lengths and finiteness). The messages are read by their fields alone
(name, position, velocity, effort, data, header.stamp), so the nodes' subscriptions, a bag
read by rosbags and the demo's recorder share one reading without importing ROS here.
"""
import math

from torque_calib_ros.core.errors import InputError, MessageError
from torque_calib_ros.core.model.joint_states import JointStates

JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
# The gauge_type parameter's values (and --gauge-type's) and the message type of each.
GAUGE_TYPES = {'array': 'std_msgs/msg/Float64MultiArray', 'joint_state': JOINT_STATE_TYPE}


def stamp_seconds(stamp):
    """Return a header stamp in seconds, or None when it is unset (zero)."""
    if stamp.sec == 0 and stamp.nanosec == 0:
        return None
    return stamp.sec + stamp.nanosec * 1e-9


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
            if len(set(names)) != len(names):
                twice = sorted({n for n in names if names.count(n) > 1})
                raise MessageError('duplicate names',
                                   f'{self.what} named twice: {", ".join(twice)}')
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
    """
    Joint positions (and velocities) in model order from messages of any joint subset.

    The merge is core/model/joint_states.py's (several publishers on one topic); extra
    joints are ignored.
    """

    def __init__(self, joint_names, robot=None):
        self.states = JointStates(joint_names)
        self.robot = robot   # when given, positions far outside the URDF limits are refused

    def read(self, msg):
        """
        -> (positions, velocities: per joint, NaN where the message gave none; or None).

        None (instead of the pair) when the message only updated some joints.
        """
        state = self.states.update(msg.name, msg.position, msg.velocity)
        if state is not None and self.robot is not None:
            try:
                self.robot.check_positions(state[0])
            except InputError as e:
                raise MessageError('out of limits', str(e)) from None
        return state


class GaugeReader:
    """Gauge readings in the sensor file's order, from either gauge message type."""

    def __init__(self, sensor_names, gauge_type):
        if gauge_type not in GAUGE_TYPES:
            raise InputError(f'gauge_type must be one of {", ".join(GAUGE_TYPES)}, '
                             f'got {gauge_type!r}')
        self.sensor_names = list(sensor_names)
        self.gauge_type = gauge_type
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
