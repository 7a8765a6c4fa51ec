"""
Offline command line: fit a calibration, estimate wrenches, simulate samples.

    python -m torque_calib_ros fit --urdf U --sensors S --samples CSV --out calibration.yaml
    python -m torque_calib_ros estimate --urdf U --calibration C --samples CSV --out wrench.csv
    python -m torque_calib_ros nominal --urdf U --sensors S --out calibration.yaml [--noise X]
    python -m torque_calib_ros simulate --urdf U --sensors S --kind calibration --out CSV
    python -m torque_calib_ros simulate --urdf U --sensors S --kind motion --peak-speed 1 --out CSV
    python -m torque_calib_ros plan --urdf U --sensors S --out poses.yaml [-n 40]
    python -m torque_calib_ros report --urdf U --calibration C --samples CSV --out report.png
    python -m torque_calib_ros fit --urdf U --sensors S --bag PATH --out calibration.yaml
    python -m torque_calib_ros identify --urdf U --calibration C --samples RUN.csv --out C_DYN.yaml

Each subcommand is a module of tools/commands/ (its options and its run); this one
dispatches. Exit codes: 0 done, 2 bad input (one line on stderr naming the problem).
"""
import sys

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.tools import EXIT_INPUT
from torque_calib_ros.tools.arguments import OneLineParser
from torque_calib_ros.tools.commands import (estimate, fit, identify, nominal, plan, report,
                                             simulate)

# In the order --help lists them.
COMMANDS = (fit, estimate, nominal, simulate, plan, identify, report)


def _parser():
    p = OneLineParser(prog='torque_calib_ros', description=__doc__.split('\n')[0])
    sub = p.add_subparsers(dest='command', required=True, parser_class=OneLineParser)
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def main(argv=None, out=None):
    args = _parser().parse_args(argv)
    try:
        args.run(args, out or sys.stdout)
    except InputError as e:
        sys.stderr.write(f'error: {e}\n')
        return EXIT_INPUT
    return 0


def command_main(command):
    """Run one command as its console script (`ros2 run torque_calib_ros fit ...`)."""
    from rclpy.utilities import remove_ros_args   # ros2 run may append --ros-args
    return main([command] + remove_ros_args(sys.argv)[1:])
