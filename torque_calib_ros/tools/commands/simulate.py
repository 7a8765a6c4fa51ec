"""
simulate: samples from the simulated crosstalking arm (sim/truth.py), for experiments.

    python -m torque_calib_ros simulate --urdf U --sensors S --kind calibration --out CSV
    python -m torque_calib_ros simulate --urdf U --sensors S --kind motion --peak-speed 1 --out CSV

calibration: static poses unloaded and under the weight; validation: static poses pushed
with known wrenches (true_* columns); motion: a time series of joint sinusoids (or a
planned trajectory) with pushes on the tool, optionally through an encoder.
"""
import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.samples import read_samples, Samples, write_samples
from torque_calib_ros.core.model.robot import STANDARD_GRAVITY
from torque_calib_ros.sim import motion, truth
from torque_calib_ros.tools.arguments import (gravity_vector, not_negative, output_file,
                                              positive, positive_count, random_seed,
                                              robot_and_layout, writing)
from torque_calib_ros.tools.validation import TRUTH_COLUMNS

JOINT_TERMS_SEED = 0


def add_parser(commands):
    p = commands.add_parser('simulate', help='samples from the simulated crosstalking arm')
    p.add_argument('--urdf', required=True)
    p.add_argument('--sensors', required=True)
    p.add_argument('--kind', choices=('calibration', 'validation', 'motion'), required=True,
                   help='motion: a time series of joint sinusoids with pushes on the tool')
    p.add_argument('--out', required=True, type=output_file, help='samples CSV to write')
    p.add_argument('--poses', type=positive_count, default=100,
                   help='poses, or with --kind motion ticks (default %(default)s)')
    p.add_argument('--max-force', type=not_negative, default=5.0,
                   help='validation and motion: pushes of 0 to this many N')
    p.add_argument('--rate', type=positive, default=1000.0,
                   help='motion: ticks a second [Hz] (default %(default)s)')
    p.add_argument('--peak-speed', type=not_negative, default=0.5,
                   help='motion: peak speed of every joint [rad/s] (default %(default)s)')
    p.add_argument('--no-motion-columns', action='store_true',
                   help='motion: leave out the v: and a: columns (positions only)')
    p.add_argument('--encoder-step', type=not_negative, default=0.0,
                   help='motion: quantise the written positions to this step [rad]')
    p.add_argument('--encoder-noise', type=not_negative, default=0.0,
                   help='motion: white noise on the written positions, one sigma [rad]')
    p.add_argument('--trajectory', help='motion: play this trajectory CSV (stamp, q:, v:, '
                   'a: columns, as plan --excitation writes) instead of sinusoids')
    p.add_argument('--offset-nm', type=not_negative, default=0.0,
                   help='motion: a constant offset on every sensor [N m], random signs')
    p.add_argument('--viscous-nm', type=not_negative, default=0.0,
                   help="motion: each joint's viscous friction on its sensor [N m s/rad]")
    p.add_argument('--coulomb-nm', type=not_negative, default=0.0,
                   help="motion: each joint's Coulomb friction on its sensor [N m]")
    p.add_argument('--load-kg', type=not_negative, default=0.5,
                   help='the calibration weight [kg] (default %(default)s)')
    p.add_argument('--gravity', type=gravity_vector, default=STANDARD_GRAVITY)
    p.add_argument('--seed', type=random_seed, default=1)
    p.set_defaults(run=run)


def run(args, out):
    """Write samples of the truth model (Table 1's 8 sensors, else random), for experiments."""
    robot, layout = robot_and_layout(args.urdf, args.sensors, args.gravity)
    layout = robot.resolve_sensors(layout)
    # The sensors are the same in every file (fixed seed); poses and noise follow --seed.
    sensors, which = truth.layout_sensors(len(layout.sensors))
    if len(layout.sensors) != len(truth.TABLE1):
        out.write(f'sensors: {which}\n')
    arm = truth.TruthArm(robot, layout, sensors)
    rng = np.random.default_rng(args.seed)
    if args.kind == 'motion':
        simulate_motion(args, robot, layout, arm, rng, out)
        return
    positions = truth.random_positions(robot, args.poses, rng)
    if args.kind == 'calibration':
        loads = [(0.0, (0.0, 0.0, 0.0))] + [(args.load_kg, com) for com in truth.CALIBRATION_BAR]
        samples = truth.calibration_samples(arm, positions, loads, rng)
        with writing('--out', args.out):
            write_samples(args.out, samples, robot.joint_names, layout.names)
        out.write(f'wrote {args.out}: {len(samples)} calibration samples\n')
        return
    wrenches = truth.random_wrenches(args.poses, rng, max_force=args.max_force)
    readings = np.array([arm.readings(q, wrench_ee=w, rng=rng)
                         for q, w in zip(positions, wrenches)])
    samples = Samples(np.arange(args.poses, dtype=float), np.zeros(args.poses),
                      np.zeros((args.poses, 3)), positions, readings)
    with writing('--out', args.out):
        write_samples(args.out, samples, robot.joint_names, layout.names,
                      extra={c: wrenches[:, k] for k, c in enumerate(TRUTH_COLUMNS)})
    out.write(f'wrote {args.out}: {args.poses} validation samples with true_* wrench columns\n')


def simulate_motion(args, robot, layout, arm, rng, out):
    """Write a time series of the arm swinging and pushed: --poses ticks at --rate."""
    if args.trajectory:
        # A planned trajectory (plan --excitation) played as it was written.
        played = read_samples(args.trajectory, robot.joint_names, [], loads=False)
        if played.velocities is None or played.accelerations is None:
            raise InputError(f'{args.trajectory}: a trajectory needs v: and a: columns for '
                             'every joint (plan --excitation writes them)')
        stamps, positions = played.stamp, played.positions
        velocities, accelerations = played.velocities, played.accelerations
        what = f'{args.trajectory} played'
    else:
        stamps = np.arange(args.poses) / args.rate
        positions, velocities, accelerations = motion.sinusoids(robot, stamps,
                                                                args.peak_speed, rng)
        what = (f'{motion.MOTION_FREQUENCY} Hz sinusoids at {args.peak_speed:g} rad/s peak, '
                f'{args.rate:g} Hz')
    count = len(stamps)
    # The arm's own: the same offsets in every file (a fixed seed, as the sensors).
    arm.joint_terms(args.offset_nm, args.viscous_nm, args.coulomb_nm,
                    np.random.default_rng(JOINT_TERMS_SEED))
    wrenches = motion.pushes(stamps, rng, args.max_force)
    readings = np.array([arm.readings(q, wrench_ee=w, rng=rng, velocities=v, accelerations=a)
                         for q, w, v, a in zip(positions, wrenches, velocities, accelerations)])
    columns = not args.no_motion_columns
    samples = Samples(stamps, np.zeros(count), np.zeros((count, 3)),
                      motion.encoder(positions, rng, args.encoder_step, args.encoder_noise),
                      readings, velocities=velocities if columns else None,
                      accelerations=accelerations if columns else None)
    with writing('--out', args.out):
        write_samples(args.out, samples, robot.joint_names, layout.names,
                      extra={c: wrenches[:, k] for k, c in enumerate(TRUTH_COLUMNS)})
    terms = (f', offsets {args.offset_nm:g} N m, friction {args.viscous_nm:g} N m s/rad + '
             f'{args.coulomb_nm:g} N m' if args.offset_nm or args.viscous_nm
             or args.coulomb_nm else '')
    out.write(f'wrote {args.out}: {count} ticks, {what}, '
              f'{"with" if columns else "without"} v: and a: columns, true_* wrench '
              f'columns{terms}\n')
