"""
nominal: a calibration for joint torques already calibrated, with no fit.

    python -m torque_calib_ros nominal --urdf U --sensors S --out calibration.yaml [--noise X]

Each gauge is sign x the torque about its nominal axis [N m]; the links' weight from the
URDF.
"""
from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.model.robot import STANDARD_GRAVITY
from torque_calib_ros.core.sensor_model.nominal import DEFAULT_NOISE, nominal_calibration
from torque_calib_ros.tools.arguments import (gravity_vector, output_file, positive,
                                              robot_and_layout, writing)


def add_parser(commands):
    p = commands.add_parser('nominal', help='a calibration for joint torques already calibrated: '
                            'each gauge = sign x the torque about its nominal axis, no fit')
    p.add_argument('--urdf', required=True, help='robot URDF file')
    p.add_argument('--sensors', required=True,
                   help="sensor layout YAML (sign: -1 for drivers that report the joint's "
                   "torque, e.g. Franka's tau_J)")
    p.add_argument('--out', required=True, type=output_file, help='calibration YAML to write')
    p.add_argument('--gravity', type=gravity_vector, default=STANDARD_GRAVITY,
                   help='gravity in base coordinates, gx,gy,gz [m/s^2] (tilted mounts)')
    p.add_argument('--noise', type=positive, default=DEFAULT_NOISE,
                   help='one sigma of each torque reading [N m], written as its '
                   'residual_rms (default %(default)s)')
    p.set_defaults(run=run)


def run(args, out):
    """Write the nominal calibration: each gauge is sign times its nominal torque [N m]."""
    robot, layout = robot_and_layout(args.urdf, args.sensors, args.gravity)
    cal = nominal_calibration(robot, layout, noise=args.noise)
    with writing('--out', args.out):
        write_calibration(args.out, cal)
    signs = [s.spec.name for s in cal.sensors if s.spec.sign < 0]
    out.write(f'{len(cal.sensors)} sensors, each gauge = sign x the torque about its nominal '
              f'axis [N m] (sign -1: {", ".join(signs) or "none"}); noise {args.noise:g} N m; '
              "links' weight from the URDF\n")
    out.write(f'wrote {args.out} (nominal calibration, model compliance, no fit)\n')
