"""Command-line argument types and loaders shared by the subcommands."""
import argparse
import math

from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot


def finite_triple(text, what, form):
    """Parse 'x,y,z' into three finite floats, or say what is wrong in one line."""
    try:
        values = [float(v) for v in text.split(',')]
    except ValueError:
        raise argparse.ArgumentTypeError(f'{what} must be {form}, got {text!r}')
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f'{what} must be 3 finite numbers, got {text!r}')
    return tuple(values)


def robot_and_layout(urdf, sensors, gravity):
    """Read the sensor layout, then the URDF with the joints the layout locks fixed."""
    layout = load_layout(sensors)
    return Robot.from_file(urdf, gravity=gravity, locked_joints=dict(layout.locked_joints)), layout
