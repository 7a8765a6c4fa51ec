"""
report: a PNG a person reads at a glance to judge a calibration.

    python -m torque_calib_ros report --urdf U --calibration C --samples S --out report.png
        [--validation V]

V is a samples CSV with the true wrench on the tool in true_* columns (ee axes), as
`simulate --kind validation` writes; its estimated versus true forces are plotted.
"""
from torque_calib_ros.core.calibration.report import write_report
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.calibration_file import read_calibration
from torque_calib_ros.core.files.samples import read_samples
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.tools.arguments import output_file, writing
from torque_calib_ros.tools.validation import truth_columns


def add_parser(commands):
    p = commands.add_parser('report', help='a PNG that shows how good a calibration is')
    p.add_argument('--urdf', required=True, help='robot URDF file')
    p.add_argument('--calibration', required=True, help='calibration YAML from fit')
    p.add_argument('--samples', required=True, help='the calibration samples CSV')
    p.add_argument('--out', required=True, type=output_file, help='PNG to write')
    p.add_argument('--validation', help='samples CSV with true_* wrench columns (ee axes)')
    p.set_defaults(run=run)


def run(args, out):
    cal = read_calibration(args.calibration)
    robot = Robot.from_file(args.urdf, gravity=cal.gravity, locked_joints=cal.locked_joints)
    cal.check_robot(robot)
    samples = read_samples(args.samples, robot.joint_names, cal.sensor_names)
    validation = None
    if args.validation:
        truth = truth_columns(args.validation)
        if truth is None:
            raise InputError(f'{args.validation}: no true_fx..true_tz columns (the true wrench '
                             'on the tool, ee axes) to validate against')
        validation = (read_samples(args.validation, robot.joint_names, cal.sensor_names,
                                   loads=False), truth)
    with writing('--out', args.out):
        force_rms = write_report(args.out, robot, cal, samples, validation)
    checked = ('' if force_rms is None else
               f' (validation force RMS (per axis) error {force_rms:.4f} N)')
    out.write(f'wrote {args.out}{checked}\n')
