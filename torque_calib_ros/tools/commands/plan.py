"""
plan: the static calibration poses, or an excitation trajectory, before the robot moves.

    python -m torque_calib_ros plan --urdf U --sensors S --out poses.yaml [-n 40]
        [--gravity gx,gy,gz] [--load-kg 0.5] [--load-com x,y,z]... [--limits joint=lo,hi]...
        [--noise 0.01] [--compare-random M]
    python -m torque_calib_ros plan --excitation --urdf U --out traj.csv [--sensors S]
        [--out-yaml traj.yaml] [--period 10] [--harmonics 5] [--duration 20] [--rate 100]
        [--speed-fraction 0.5] [--max-acceleration 2] [--home q1,...,qn]
        [--limits joint=lo,hi]... [--budget 20] [--seed 0] [--gravity gx,gy,gz]

Static poses: prints per sensor the expected standard errors of gamma, axis tilt and offset
at the stated gauge noise, or why the sensor would stay unidentifiable and what to do about
it. --excitation: a Fourier-series trajectory for identifying the arm's dynamics
(core/identification/excitation.py), written as a CSV (stamp, q:, v:, a: per joint) and a
YAML of trajectory_msgs/JointTrajectory's fields; prints how much of each limit it uses and
its condition number beside a random trajectory's.
"""
import argparse
import json
import math
import os

import numpy as np

from torque_calib_ros.core.calibration.pose_planning import (DEFAULT_NOISE_TORQUE,
                                                             design_frame_std, load_cases,
                                                             plan_poses, random_poses)
from torque_calib_ros.core.calibration.poses_file import DEG, MM, write_poses
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.atomic import write_atomic
from torque_calib_ros.core.files.samples import format_table
from torque_calib_ros.core.identification import excitation
from torque_calib_ros.core.model.robot import Robot, STANDARD_GRAVITY
from torque_calib_ros.tools.arguments import (count_or_zero, finite_triple, gravity_vector,
                                              output_file, output_problem, positive_count,
                                              random_seed, robot_and_layout,
                                              terminal_stages, writing)

DEFAULT_POSES = 40
DEFAULT_LOAD_KG = 0.5


def load_com(text):
    return finite_triple(text, '--load-com', 'x,y,z in m')


def joint_range(text):
    name, _, values = text.partition('=')
    try:
        lo, hi = (float(v) for v in values.split(','))
    except ValueError:
        raise argparse.ArgumentTypeError(f'need joint=lo,hi in rad, got {text!r}')
    return name.strip(), (lo, hi)


def positions(text):
    try:
        return tuple(float(v) for v in text.split(','))
    except ValueError:
        raise argparse.ArgumentTypeError(f'need q1,...,qn in rad, got {text!r}')


def add_parser(commands):
    p = commands.add_parser('plan', help='choose static calibration poses before taking data')
    p.add_argument('--urdf', required=True, help='robot URDF file')
    p.add_argument('--sensors', help='sensor layout YAML (required for static poses; with '
                   '--excitation optional, for the joints it locks)')
    p.add_argument('--out', required=True, type=output_file,
                   help='poses YAML to write (with --excitation: the trajectory CSV)')
    p.add_argument('-n', '--poses', type=positive_count, default=DEFAULT_POSES,
                   help='number of static samples (pose and load) (default %(default)s)')
    p.add_argument('--gravity', type=gravity_vector, default=STANDARD_GRAVITY,
                   help='gravity in base coordinates, gx,gy,gz [m/s^2] (tilted mounts)')
    p.add_argument('--load-kg', type=float, default=DEFAULT_LOAD_KG,
                   help='the calibration weight [kg] (default %(default)s)')
    p.add_argument('--load-com', type=load_com, action='append', default=None,
                   help='a point the weight can hang at, x,y,z in the ee frame [m]; repeat '
                   'for each point (default: the ee origin only); unloaded poses are '
                   'always planned too')
    p.add_argument('--limits', type=joint_range, action='append', default=[],
                   help='keep-out: joint=lo,hi [rad], narrower than the URDF limits')
    p.add_argument('--noise', type=float, default=DEFAULT_NOISE_TORQUE,
                   help='gauge noise, one sigma, as torque about the sensing axis [N m] '
                   '(default %(default)s)')
    p.add_argument('--seed', type=random_seed, default=0,
                   help='seed of the candidate poses (of the random starts with --excitation)')
    p.add_argument('--compare-random', type=count_or_zero, default=0, metavar='M',
                   help='also print how the plan compares with M random poses')
    add_excitation_arguments(p)
    p.set_defaults(run=run)


# Option -> (type, default, help); None until given, so that static poses can refuse them.
EXCITATION_OPTIONS = {
    '--out-yaml': (output_file, None, 'the JointTrajectory YAML (default: --out with .yaml)'),
    '--period': (float, excitation.DEFAULT_PERIOD, 'period of the Fourier series [s]'),
    '--harmonics': (positive_count, excitation.DEFAULT_HARMONICS, 'harmonics per joint'),
    '--duration': (float, None, 'length [s], whole periods (default '
                   f'{excitation.DEFAULT_PERIODS} periods)'),
    '--rate': (float, 100.0, 'sample rate of the written trajectory [Hz]'),
    '--speed-fraction': (float, excitation.DEFAULT_SPEED_FRACTION,
                         'peak speed allowed, share of the URDF velocity limit (or '
                         f'{excitation.DEFAULT_SPEED:g} rad/s without one)'),
    '--max-acceleration': (float, excitation.DEFAULT_MAX_ACCELERATION,
                           'peak acceleration allowed [rad/s^2]'),
    '--home': (positions, None, "start and end pose, q1,...,qn [rad] in the URDF's joint "
               'order (default: mid-range, 0 for continuous joints)'),
    '--budget': (float, excitation.DEFAULT_BUDGET, 'optimisation time [s]'),
}


def add_excitation_arguments(p):
    p.add_argument('--excitation', action='store_true',
                   help='plan an excitation trajectory for identifying the dynamics instead')
    for option, (kind, default, text) in EXCITATION_OPTIONS.items():
        shown = '' if default is None else f' (default {default:g})'
        p.add_argument(option, type=kind, default=None, help=f'--excitation: {text}{shown}')


def _std_text(std):
    return (f'{100 * std[0]:>10.3f}{DEG * max(std[1:3]):>10.3f}'
            f'{MM * max(std[3:5]):>11.3f}')


def compare_random(robot, layout, plan, count, load_kg, load_coms, limits, noise, seed):
    """Return the std ratios plan / random poses (loads in turn), identifiable sensors only."""
    rng = np.random.default_rng([seed, 1])
    positions = random_poses(robot, count, rng, limits)
    cases = load_cases(load_kg, load_coms)
    masses = [cases[k % len(cases)][0] for k in range(count)]
    coms = [cases[k % len(cases)][1] for k in range(count)]
    random_std = design_frame_std(robot, layout, positions, masses, coms, noise)
    planned = np.array([o.frame_std for o in plan.outlook if o.identifiable])
    used = [k for k, o in enumerate(plan.outlook) if o.identifiable]
    return planned / random_std[used]


def run(args, out):
    if args.excitation:
        return run_excitation(args, out)
    given = [o for o in EXCITATION_OPTIONS if getattr(args, o[2:].replace('-', '_')) is not None]
    if given:
        raise InputError(f'{given[0]} goes with --excitation')
    if not args.sensors:
        raise InputError('plan needs --sensors (the sensor layout) for static poses')
    robot, layout = robot_and_layout(args.urdf, args.sensors, args.gravity)
    coms = args.load_com or [(0.0, 0.0, 0.0)]
    limits = dict(args.limits)
    plan = plan_poses(robot, layout, args.poses, args.load_kg, coms, limits=limits,
                      noise_torque=args.noise, seed=args.seed)
    with writing('--out', args.out):
        write_poses(args.out, plan, robot, args.load_kg)
    groups = {}
    for p in plan.poses:
        groups[(p.load_kg, p.load_com)] = groups.get((p.load_kg, p.load_com), 0) + 1
    text = ', '.join(('unloaded' if m == 0 else f'{m:g} kg at {list(c)}') + f': {n}'
                     for (m, c), n in groups.items())
    out.write(f'wrote {args.out}: {len(plan.poses)} poses within the joint limits ({text}); '
              f'the weight is moved {plan.load_moves} times\n')
    out.write(f'expected one-sigma errors at gauge noise {args.noise:g} N m:\n')
    out.write(f'{"sensor":<16}{"gamma %":>10}{"axis deg":>10}{"offset mm":>11}'
              f'{"vs random":>11}  identifiable\n')
    for o in plan.outlook:
        if o.frame_std is None:
            out.write(f'{o.name:<16}{"-":>10}{"-":>10}{"-":>11}{"-":>11}  NO: {o.reason}\n')
            continue
        verdict = 'yes' if o.identifiable else f'NO: {o.reason}'
        note = f' ({o.note})' if o.note else ''
        out.write(f'{o.name:<16}{_std_text(o.frame_std)}{float(np.max(o.random_ratio)):>11.2f}'
                  f'  {verdict}{note}\n')
    out.write(f'(vs random: worst ratio of these errors to those of {len(plan.poses)} random '
              'poses with the loads taken in turn; below 1 is better)\n')
    if args.compare_random > 0:
        ratio = compare_random(robot, layout, plan, args.compare_random, args.load_kg, coms,
                               limits, args.noise, args.seed)
        out.write(f'against {args.compare_random} random poses: standard-error ratio median '
                  f'{np.median(ratio):.2f}, worst {ratio.max():.2f} '
                  f'(identifiable sensors, gamma, both tilts, both offsets)\n')
    return plan


# Rows of the written trajectory: beyond this the YAML is too big for one message anyway.
MAX_POINTS = 1_000_000


def _option(args, option):
    value = getattr(args, option[2:].replace('-', '_'))
    return EXCITATION_OPTIONS[option][1] if value is None else value


def _sample_times(args, period):
    """Return the written samples' stamps: whole periods at about --rate."""
    rate = _option(args, '--rate')
    duration = args.duration if args.duration is not None else excitation.DEFAULT_PERIODS * period
    periods = duration / period
    if not (math.isfinite(periods) and periods >= 1.0 - 1e-9
            and abs(periods - round(periods)) < 1e-6):
        raise InputError(f'--duration {duration:g} s must be a whole number of '
                         f'--period {period:g} s')
    if not (math.isfinite(rate) and rate > 0.0):
        raise InputError(f'--rate must be positive, got {rate:g}')
    duration = round(periods) * period
    count = max(1, math.ceil(duration * rate - 1e-6)) + 1
    if count > MAX_POINTS:
        raise InputError(f'--rate {rate:g} Hz over {duration:g} s is {count} points: at most '
                         f'{MAX_POINTS}')
    return np.linspace(0.0, duration, count)


def _output_paths(args):
    """Return the CSV and YAML paths, checked before the optimiser spends its budget."""
    paths = [args.out, args.out_yaml or os.path.splitext(args.out)[0] + '.yaml']
    if os.path.abspath(paths[0]) == os.path.abspath(paths[1]):
        raise InputError(f'--out-yaml {paths[1]} is --out: give the YAML another name')
    # --out and a given --out-yaml were checked as arguments; the YAML named after --out not.
    problem = None if args.out_yaml else output_problem(paths[1])
    if problem:
        raise InputError(f'--out-yaml (default: --out with .yaml): {problem}')
    return paths


def _yaml_numbers(values):
    # Fixed point: PyYAML reads 1e-05 (no dot) as a string, 0.000010000 as a float.
    return '[' + ', '.join(f'{v:.9f}' for v in values) + ']'


def trajectory_yaml(names, times, q, v, a, header):
    """Text of a YAML with trajectory_msgs/JointTrajectory's fields, `header` as comments."""
    lines = [f'# {h}' for h in header]
    lines.append('joint_names: [' + ', '.join(json.dumps(n) for n in names) + ']')
    lines.append('points:')
    for t, qk, vk, ak in zip(times, q, v, a):
        sec, nanosec = divmod(int(round(t * 1e9)), 10 ** 9)
        lines += [f'- positions: {_yaml_numbers(qk)}', f'  velocities: {_yaml_numbers(vk)}',
                  f'  accelerations: {_yaml_numbers(ak)}',
                  f'  time_from_start: {{sec: {sec}, nanosec: {nanosec}}}']
    return '\n'.join(lines) + '\n'


def run_excitation(args, out):
    if args.sensors:
        robot = robot_and_layout(args.urdf, args.sensors, args.gravity)[0]
    else:
        robot = Robot.from_file(args.urdf, gravity=args.gravity)
    names = robot.joint_names
    csv_path, yaml_path = _output_paths(args)
    basis = excitation.FourierBasis(_option(args, '--period'), _option(args, '--harmonics'))
    times = _sample_times(args, basis.period)
    limits = excitation.excitation_limits(robot, _option(args, '--speed-fraction'),
                                          _option(args, '--max-acceleration'), dict(args.limits))
    plan = excitation.plan_excitation(robot, limits, basis, args.home, seed=args.seed,
                                      budget=_option(args, '--budget'),
                                      stage=terminal_stages('plan'))
    q, v, a = plan.trajectory.evaluate(times)
    head = (['stamp'] + [f'q:{n}' for n in names] + [f'v:{n}' for n in names]
            + [f'a:{n}' for n in names])
    with writing('--out', csv_path):
        write_atomic(csv_path, format_table(head, np.hstack([times[:, None], q, v, a]),
                                            ['%r'] * len(head)))
    rate = (len(times) - 1) / times[-1]
    condition = (f'condition number {plan.condition:.4g} (a random trajectory within the same '
                 f'limits: {plan.random_condition:.4g}); {plan.base_parameters} base '
                 f'parameters of {plan.parameters}')
    ranges = ', '.join(f'{n} [{lo:.4g}, {hi:.4g}]' for n, lo, hi in
                       zip(names, limits.lower, limits.upper))
    header = ['trajectory_msgs/JointTrajectory fields, from torque_calib_ros plan --excitation',
              f'Fourier series: period {basis.period:g} s, {basis.harmonics} harmonics, '
              f'{times[-1]:g} s, {len(times)} points at {rate:g} Hz; at rest at home at '
              'both ends',
              f'positions [rad]: {ranges}',
              'speed: ' + ', '.join(f'{s:.4g}' for s in limits.speed)
              + f' rad/s; acceleration {limits.acceleration[0]:g} rad/s^2', condition]
    with writing('--out-yaml', yaml_path):
        write_atomic(yaml_path, trajectory_yaml(names, times, q, v, a, header))
    periods = round(times[-1] / basis.period)
    out.write(f'wrote {csv_path} and {yaml_path}: {times[-1]:g} s ({periods} periods of '
              f'{basis.period:g} s, {basis.harmonics} harmonics), {len(times)} points at '
              f'{rate:g} Hz, at rest at home at both ends\n')
    position, speed, acceleration = plan.usage()
    out.write(f'{"joint":<24}{"home":>8}{"min":>8}{"max":>8}{"range %":>9}{"speed %":>9}'
              f'{"accel %":>9}\n')
    for k, n in enumerate(names):
        out.write(f'{n:<24}{plan.trajectory.home[k]:>8.3f}{q[:, k].min():>8.3f}'
                  f'{q[:, k].max():>8.3f}{100 * position[k]:>9.0f}'
                  f'{100 * speed[k] * limits.speed[k] / limits.velocity_limit[k]:>9.0f}'
                  f'{100 * acceleration[k]:>9.0f}\n')
    out.write('(range: of the room from home to the limit it moves towards; speed: of the '
              'URDF velocity limit; accel: of --max-acceleration)\n')
    if plan.scale < 0.999:
        out.write(f'note: the optimised motion overshot a limit between its grid points; '
                  f'scaled down to {100 * plan.scale:.1f} % to keep within them\n')
    out.write(f'{condition} (optimised for {plan.seconds:.1f} s)\n')
    out.write('not checked: collisions with the arm itself, its table or its cell; keep them '
              'out with --home and --limits, and play it slowly first\n')
    return plan
