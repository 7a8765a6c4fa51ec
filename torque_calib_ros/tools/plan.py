"""
plan: choose the static calibration poses before anyone moves the robot.

    python -m torque_calib_ros plan --urdf U --sensors S --out poses.yaml [-n 40]
        [--gravity gx,gy,gz] [--load-kg 0.5] [--load-com x,y,z]... [--limits joint=lo,hi]...
        [--noise 0.01] [--compare-random M]

Prints per sensor the expected standard errors of gamma, axis tilt and offset at the stated
gauge noise, or why the sensor would stay unidentifiable and what to do about it.
"""
import argparse

import numpy as np

from torque_calib_ros.core.calibration.pose_planning import (DEFAULT_NOISE_TORQUE,
                                                             design_frame_std, load_cases,
                                                             plan_poses, random_poses)
from torque_calib_ros.core.files.poses_file import DEG, MM, write_poses
from torque_calib_ros.tools.arguments import finite_triple, robot_and_layout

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


def add_arguments(p, gravity_type, default_gravity):
    p.add_argument('--urdf', required=True, help='robot URDF file')
    p.add_argument('--sensors', required=True, help='sensor layout YAML')
    p.add_argument('--out', required=True, help='poses YAML to write')
    p.add_argument('-n', '--poses', type=int, default=DEFAULT_POSES,
                   help='number of static samples (pose and load) (default %(default)s)')
    p.add_argument('--gravity', type=gravity_type, default=default_gravity,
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
    p.add_argument('--seed', type=int, default=0, help='seed of the candidate poses')
    p.add_argument('--compare-random', type=int, default=0, metavar='M',
                   help='also print how the plan compares with M random poses')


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
    robot, layout = robot_and_layout(args.urdf, args.sensors, args.gravity)
    coms = args.load_com or [(0.0, 0.0, 0.0)]
    limits = dict(args.limits)
    plan = plan_poses(robot, layout, args.poses, args.load_kg, coms, limits=limits,
                      noise_torque=args.noise, seed=args.seed)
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
