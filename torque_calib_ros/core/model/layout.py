"""
Sensor layout: which torque sensors exist and where their nominal frames are.

Two forms per sensor, as in config/sensors.yaml:
  {name, joint}            nominal frame = the joint frame, z along the (signed) joint axis
  {name, link, xyz, rpy}   nominal frame fixed in a link; z is the sensing axis
Either takes `sign: -1` (default +1) for a driver that reports the torque the joint applies
to the distal side (Franka's tau_J) rather than the load the distal side exerts on the
sensor, which is what this package's gauge model reads: the nominal gauge is sign times
the torque about the nominal z axis (core.sensor_model.nominal).
The robot model resolves joint sensors to the link form (robot.Robot.resolve_sensors), and
the calibration file stores only the resolved, explicit form.

`locked_joints: {<joint>: <position>}` (optional) fixes joints the data do not carry, such
as the fingers of a gripper with its own driver, at a position [rad or m].
"""
from dataclasses import dataclass
import math
from typing import Optional, Tuple

from torque_calib_ros.core.errors import InputError
import yaml


@dataclass(frozen=True)
class SensorSpec:
    name: str
    link: Optional[str] = None          # parent link of the nominal frame (None until resolved)
    xyz: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    joint: Optional[str] = None         # set for joint sensors
    sign: int = 1                       # -1: the driver reports the joint's torque (module)


@dataclass(frozen=True)
class SensorLayout:
    ee_frame: str
    sensors: Tuple[SensorSpec, ...]
    locked_joints: Tuple[Tuple[str, float], ...] = ()   # (joint, position), see the module

    @property
    def names(self):
        return [s.name for s in self.sensors]


def _vector3(value, what):
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise InputError(f'{what} must be a list of 3 numbers, got {value!r}')
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f'{what} must be a list of 3 numbers, got {value!r}') from None
    if not all(math.isfinite(v) for v in out):
        raise InputError(f'{what} must be finite, got {value!r}')
    return out


def parse_sensor(entry, where):
    """One sensor entry (a dict from YAML) -> SensorSpec."""
    if not isinstance(entry, dict):
        raise InputError(f'{where}: a sensor must be a mapping, got {entry!r}')
    name = entry.get('name')
    if not isinstance(name, str) or not name.strip():
        raise InputError(f'{where}: sensor without a name')
    unknown = set(entry) - {'name', 'joint', 'link', 'xyz', 'rpy', 'sign'}
    if unknown:
        raise InputError(f'{where}: sensor {name!r} has unknown keys {sorted(unknown)}')
    if ('joint' in entry) == ('link' in entry):
        raise InputError(f'{where}: sensor {name!r} needs exactly one of "joint" or "link"')
    if 'joint' in entry:
        if 'xyz' in entry or 'rpy' in entry:
            raise InputError(f'{where}: joint sensor {name!r} takes no xyz/rpy '
                             '(its frame is the joint frame)')
        joint = entry['joint']
        if not isinstance(joint, str):
            raise InputError(f'{where}: sensor {name!r}: joint must be a name')
        return SensorSpec(name=name, joint=joint, sign=parse_sign(entry, name, where))
    link = entry['link']
    if not isinstance(link, str):
        raise InputError(f'{where}: sensor {name!r}: link must be a name')
    return SensorSpec(name=name, link=link,
                      xyz=_vector3(entry.get('xyz', [0, 0, 0]), f'{where}: sensor {name!r} xyz'),
                      rpy=_vector3(entry.get('rpy', [0, 0, 0]), f'{where}: sensor {name!r} rpy'),
                      sign=parse_sign(entry, name, where))


def parse_sign(entry, name, where):
    """Return a sensor entry's `sign` (+1 when absent); anything but +1 or -1 is refused."""
    sign = entry.get('sign', 1)
    if isinstance(sign, bool) or not isinstance(sign, (int, float)) or sign not in (1, -1):
        raise InputError(f'{where}: sensor {name!r}: sign must be 1 or -1 (-1: the driver '
                         f'reports the torque the joint applies), got {sign!r}')
    return int(sign)


def parse_layout(data, where):
    """Validate the sensors YAML document (already parsed) into a SensorLayout."""
    if not isinstance(data, dict):
        raise InputError(f'{where}: expected a mapping with ee_frame and sensors')
    ee_frame = data.get('ee_frame')
    if not isinstance(ee_frame, str) or not ee_frame:
        raise InputError(f'{where}: missing ee_frame (the frame whose wrench is estimated)')
    entries = data.get('sensors')
    if not isinstance(entries, list) or not entries:
        raise InputError(f'{where}: "sensors" must be a non-empty list')
    sensors = tuple(parse_sensor(e, f'{where}: sensors[{k}]') for k, e in enumerate(entries))
    seen = set()
    for s in sensors:
        if s.name in seen:
            raise InputError(f'{where}: duplicate sensor name {s.name!r}')
        seen.add(s.name)
    return SensorLayout(ee_frame=ee_frame, sensors=sensors,
                        locked_joints=parse_locked_joints(data.get('locked_joints'), where))


def parse_locked_joints(value, where):
    """{joint: position} -> ((joint, position), ...), each position a finite number."""
    if value is None:
        return ()
    if not isinstance(value, dict):
        raise InputError(f'{where}: locked_joints must map joint names to positions, '
                         f'got {value!r}')
    out = []
    for name, position in value.items():
        if not isinstance(name, str):
            raise InputError(f'{where}: locked_joints: {name!r} is not a joint name')
        if isinstance(position, bool) or not isinstance(position, (int, float)) \
                or not math.isfinite(position):
            raise InputError(f'{where}: locked_joints: {name} must be a finite position '
                             f'[rad or m], got {position!r}')
        out.append((name, float(position)))
    return tuple(out)


def load_yaml(path):
    """Read a YAML file; any failure becomes one InputError line naming the file."""
    try:
        with open(path, 'r', encoding='utf-8') as f:
            # libyaml's loader when PyYAML has it: the same documents, 5 to 10x faster.
            return yaml.load(f, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
    except OSError as e:
        raise InputError(f'cannot read {path}: {e.strerror}') from None
    except UnicodeDecodeError:
        raise InputError(f'{path}: not UTF-8 text') from None
    except yaml.YAMLError as e:
        mark = getattr(e, 'problem_mark', None)
        at = f' at line {mark.line + 1}' if mark is not None else ''
        raise InputError(f'{path}: malformed YAML{at}') from None


def load_layout(path):
    return parse_layout(load_yaml(path), str(path))
