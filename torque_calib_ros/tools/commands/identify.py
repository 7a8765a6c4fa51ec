"""
identify: the arm's dynamics from a run of it moving, written into a calibration.

    python -m torque_calib_ros identify --urdf U --calibration CAL.yaml --samples RUN.csv
        --out CAL_DYN.yaml [--terms auto|inertia,offsets,friction] [--validate RUN2.csv]
        [--force]
    python -m torque_calib_ros identify --urdf U --calibration CAL.yaml --bag BAG --out ...

The run is a recording of the arm moving with nothing touching the tool (plan --excitation
writes a trajectory to play). Its joint motion is what estimate would use of the same file
(the v: and a: columns, or the positions differentiated within segments, zero phase);
from a bag, each gauge sample is paired with the joint state of its instant as the nodes
pair them. The output is the input calibration with a `dynamics` section that records the
data and the held-out figures; estimate and the estimator node read it. A run that does
not excite the dynamics is refused with what to move (--force writes it, with a warning);
the figures reported come from data that neither fitted nor chose the model: --validate's
second run, or the run's last block.
"""
import argparse

import numpy as np

from torque_calib_ros.core.errors import InputError, MessageError
from torque_calib_ros.core.estimation.inputs import GAUGE_TYPES
from torque_calib_ros.core.estimation.pairing import JointSample, PairingBuffer
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.files.samples import read_samples, Samples
from torque_calib_ros.core.forked import cores
from torque_calib_ros.core.model.joint_motion import DEFAULT_BANDWIDTH
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.sensor_model.dynamics_model import TERMS
from torque_calib_ros.tools.arguments import bandwidth, output_file, terminal_stages, writing
from torque_calib_ros.tools.bag import read_messages

# As the estimator node pairs a gauge sample with its joint state (its default).
MAX_SYNC_ERROR = 0.005   # s


def terms_option(text):
    if text == 'auto':
        return None
    terms = tuple(t.strip() for t in text.split(',') if t.strip())
    unknown = [t for t in terms if t not in TERMS]
    if unknown:
        raise argparse.ArgumentTypeError(f'unknown term {unknown[0]!r} (use auto or a list of '
                                         f'{", ".join(TERMS)})')
    return tuple(t for t in TERMS if t in terms or t == 'inertia')


def add_parser(commands):
    p = commands.add_parser('identify', help="the arm's dynamics (inertials, offsets, friction) "
                            'from a run of it moving, into a calibration')
    p.add_argument('--urdf', required=True, help='robot URDF file')
    p.add_argument('--calibration', required=True,
                   help='calibration YAML (from fit or nominal) to identify on top of')
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument('--samples', help='samples CSV of the arm moving, nothing touching')
    source.add_argument('--bag', help='ROS 2 bag of the arm moving (mcap or sqlite3)')
    p.add_argument('--joint-states-topic', default='/joint_states', help='with --bag')
    p.add_argument('--gauges-topic', default='/gauges', help='with --bag')
    p.add_argument('--gauge-type', choices=tuple(GAUGE_TYPES), default='array',
                   help='with --bag')
    p.add_argument('--out', required=True, type=output_file, help='calibration YAML to write')
    p.add_argument('--terms', type=terms_option, default=None, metavar='auto|TERMS',
                   help='model terms, comma separated, of: inertia (always), offsets, '
                   'friction; default auto: chosen by held-out error on this run')
    p.add_argument('--validate', metavar='RUN.csv',
                   help='samples CSV of a second run (another motion, nothing touching) that '
                   'the reported held-out figures come from; default: the last 20 %% of the '
                   'run, said when it repeats the rest (a periodic excitation)')
    p.add_argument('--force', action='store_true',
                   help='write a run that does not excite the dynamics (too little range, '
                   'speed or independence of the joints) instead of refusing it, with a '
                   'warning in the file')
    p.add_argument('--differentiation-bandwidth', type=bandwidth, default=None,
                   help='Hz, when the joint motion is differentiated from the positions '
                   f'(default {DEFAULT_BANDWIDTH:g})')
    p.set_defaults(run=run)


def samples_of_bag(args, robot, sensor_names):
    """Pair each gauge sample of a bag with the joint state of its instant: Samples."""
    messages = read_messages(args.bag, robot.joint_names, sensor_names,
                             args.joint_states_topic, args.gauges_topic, args.gauge_type)[0]
    pairing = PairingBuffer(MAX_SYNC_ERROR)
    stamps, positions, velocities, readings = [], [], [], []
    has_velocities = True
    for kind, stamp, arrival, values, v in messages:
        if kind == 'joint_state':
            pairing.add(JointSample(stamp, arrival, list(values),
                                    None if v is None else list(v)))
            has_velocities = has_velocities and v is not None
            continue
        try:
            joint = pairing.pair(stamp, arrival)
        except MessageError:
            continue          # no joint state of its instant (as the nodes drop it)
        joint, _ = pairing.joint_at(stamp, joint)
        stamps.append(joint.stamp if stamp is None else stamp)
        positions.append(joint.positions)
        velocities.append(joint.velocities)
        readings.append(values)
    if not stamps:
        raise InputError(f'bag {args.bag}: no gauge sample has a joint state within '
                         f'{MAX_SYNC_ERROR:g} s')
    n = len(stamps)
    return Samples(np.array(stamps, dtype=float), np.zeros(n), np.zeros((n, 3)),
                   np.array(positions, dtype=float), np.array(readings, dtype=float),
                   velocities=(np.array(velocities, dtype=float) if has_velocities
                               and all(v is not None for v in velocities) else None))


def run(args, out):
    stage = terminal_stages('identify')
    cal = read_calibration(args.calibration)
    robot = Robot.from_file(args.urdf, gravity=cal.gravity, locked_joints=cal.locked_joints)
    cal.check_robot(robot)
    names = cal.sensor_names
    if args.bag:
        samples, source = samples_of_bag(args, robot, names), args.bag
    else:
        samples, source = read_samples(args.samples, robot.joint_names, names,
                                       loads=False), args.samples
    # Imported here: it loads scipy.optimize (about 1 s), which no other command of the
    # command line needs and each would pay at start-up.
    from torque_calib_ros.core.identification.run_recording import identify_recording
    validate = None if not args.validate else (
        read_samples(args.validate, robot.joint_names, names, loads=False), args.validate)
    result, motion = identify_recording(robot, cal, samples, source,
                                        args.differentiation_bandwidth or DEFAULT_BANDWIDTH,
                                        args.terms, stage, validate, args.force,
                                        workers=cores())
    for line in motion.lines() + result.lines:
        out.write(line + '\n')
    with writing('--out', args.out):
        write_calibration(args.out, result.calibration)
    out.write(f'wrote {args.out} ({len(samples)} rows, '
              f'{result.dynamics.data["seconds"]:.1f} s of motion)\n')
