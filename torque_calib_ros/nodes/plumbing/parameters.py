"""Node parameters: declaration with descriptors and ranges, --help text, the shared specs."""
import argparse
from dataclasses import dataclass
import textwrap
from typing import Optional, Tuple

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.inputs import GAUGE_TYPES
from torque_calib_ros.core.estimation.pairing import MAX_SYNC_ERROR

HELP_WIDTH = 99
HELP_INDENT = '      '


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
        # rclpy and its messages (0.1 s of import) where a node uses them: the offline
        # commands read these specs for their defaults (fit --bag) and never declare them.
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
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
    import rclpy.exceptions   # as in ParameterSpec.descriptor: a node's alone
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
                  'is used for pairing).',
                  constraints='One of: ' + ', '.join(GAUGE_TYPES) + '.'),
    ParameterSpec('max_sync_error', MAX_SYNC_ERROR, 'gauge samples further than this from the '
                  'nearest joint state are not used [s].', limits=(1e-6, 10.0)),
)


def parse_help(prog, description, specs, argv):
    """--help over the non-ROS arguments: prints the parameters, exits 0 before any DDS."""
    parser = argparse.ArgumentParser(prog=prog, description=description,
                                     epilog=parameters_help(specs),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    import rclpy.utilities   # as in ParameterSpec.descriptor: a node's alone
    try:
        own = rclpy.utilities.remove_ros_args(argv)[1:]
    except RuntimeError as e:   # rclpy's RCLInvalidROSArgsError: a malformed --ros-args
        parser.error(str(e).splitlines()[0])
    parser.parse_args(own)
