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

Exit codes: 0 done, 2 bad input (one line on stderr naming the problem).
"""
import argparse
import sys
import time

import numpy as np

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.calibration.link_inertia import MODES
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.estimation.sample_checks import FRAMES, MODELS, NOMINAL
from torque_calib_ros.core.estimation.weighted_solve import DEFAULT_MAX_CONDITION
from torque_calib_ros.core.files.atomic import write_atomic
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.files.samples import format_blocks, read_samples, Samples, write_samples
from torque_calib_ros.core.model.file_motion import (joint_motion_of, motion_source, motion_text,
                                                     refuse_moving)
from torque_calib_ros.core.model.joint_motion import (CAUSAL_BANDWIDTH, check_bandwidth,
                                                      DEFAULT_BANDWIDTH)
from torque_calib_ros.core.model.robot import Robot, STANDARD_GRAVITY
from torque_calib_ros.core.model.segments import segment_rows, SegmentRule
from torque_calib_ros.core.sensor_model.calibration import DEFAULT_COM_PRIOR, DEFAULT_MASS_PRIOR
from torque_calib_ros.core.sensor_model.nominal import DEFAULT_NOISE, nominal_calibration
from torque_calib_ros.sim import motion, truth
from torque_calib_ros.tools import EXIT_INPUT
from torque_calib_ros.tools import identify as identify_tool
from torque_calib_ros.tools import plan as plan_tool
from torque_calib_ros.tools import report as report_tool
from torque_calib_ros.tools.arguments import (finite_triple, OneLineParser, output_file,
                                              positive_count, random_seed, robot_and_layout,
                                              writing)
from torque_calib_ros.tools.bag import GAUGE_TYPES, read_messages
from torque_calib_ros.tools.fit_bag import add_bag_arguments, samples_from_bag
from torque_calib_ros.tools.fit_report import print_goodness, print_link_table
from torque_calib_ros.tools.validation import TRUTH_COLUMNS, WRENCH_COLUMNS

ESTIMATE_HELP = """\
Estimate the wrench ON the tool for each sample of a file, or replay a bag as the node.

What is assumed about the input is printed. The rows are split into segments at time
gaps over 0.5 s and at position steps no joint can make between two stamps (twice its
URDF velocity limit, or 10 rad/s without one): nothing is differentiated across a split.
  - a file of independent static poses (rows of different poses, whatever their
    stamps): every row is a segment of its own and taken as still;
  - a stream that jumps between held poses (velocities zero, or none): each held pose
    is a segment, still while held;
  - smooth motion: differentiated within its segment (zero phase by default, the node's
    causal filters with --causal), or v: and a: columns as given;
  - motion with gaps, or two recordings joined: a new segment after each gap or jump.
--causal and --bag run the estimator node's own pipeline (its fault monitor included)
with its default parameters; a withheld or dropped sample gives a row of NaN.
"""
FULL_WRENCH, FORCE_ONLY = 6, 3
JOINT_TERMS_SEED = 0


def gravity_vector(text):
    return finite_triple(text, 'gravity', 'gx,gy,gz in m/s^2')


def bandwidth(text):
    try:
        return check_bandwidth(float(text))
    except (ValueError, InputError) as e:
        raise argparse.ArgumentTypeError(str(e) if isinstance(e, InputError)
                                         else f'not a number: {text!r}')


def condition_limit(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}')
    if not value >= 1.0:
        raise argparse.ArgumentTypeError(f'must be at least 1, got {text}')
    return value


def print_fit_table(cal, out):
    out.write(f'{"sensor":<16}{"gamma":>12}{"crosstalk %":>13}{"kappa mm":>10}'
              f'{"residual":>11}  identifiable\n')
    for s in cal.sensors:
        if s.identifiable:
            kappa = '-' if s.axial_sensitivity is None else f'{1000 * s.axial_sensitivity:.2f}'
            note = f' ({s.note})' if s.note else ''
            out.write(f'{s.spec.name:<16}{s.frame.gamma:>12.2f}{s.crosstalk_percent:>13.1f}'
                      f'{kappa:>10}{s.residual_rms:>11.3g}  yes{note}\n')
        else:
            out.write(f'{s.spec.name:<16}{"-":>12}{"-":>13}{"-":>10}{s.residual_rms:>11.3g}'
                      f'  no: {s.reason}\n')
    for e in cal.excluded_samples:
        out.write(f'excluded sample row {e["row"]}: {e["reason"]}\n')
    held = ', '.join(f'{m} {v:.4f} N' for m, v in cal.held_out_force_rms.items())
    out.write(f'model: {cal.model} (held-out force RMS: {held or "n/a"})\n')
    usable = sum(s.identifiable for s in cal.sensors)
    if usable < FULL_WRENCH:
        out.write(f'warning: {usable} identifiable sensors: a full wrench needs {FULL_WRENCH}; '
                  f'estimate --force-only needs {FORCE_ONLY}\n')


def terminal_stages(command, stream=None):
    """
    Return a callable that says on a terminal which stage a long command is at, else None.

    Stage lines go to stderr with the time since the start, only when it is a terminal: a
    script's or a pipe's output stays what it was.
    """
    stream = stream or sys.stderr
    if not stream.isatty():
        return None
    start = time.monotonic()

    def stage(text):
        stream.write(f'{command}: {time.monotonic() - start:5.1f} s  {text}\n')
        stream.flush()
    return stage


def run_fit(args, out):
    robot, layout = robot_and_layout(args.urdf, args.sensors, args.gravity)
    if args.bag:
        samples = samples_from_bag(args, robot, layout, out)
    elif args.loads or args.samples_out:
        raise InputError('--loads and --samples-out go with --bag')
    else:
        samples = read_samples(args.samples, robot.joint_names, layout.names)
        refuse_moving(args.samples, samples, robot.joint_names)
    cal = fit_calibration(robot, layout, samples, link_gravity=not args.no_link_gravity,
                          model=args.model, link_inertia=args.link_inertia,
                          mass_prior=args.mass_prior, com_prior=args.com_prior,
                          stage=terminal_stages('fit'))
    with writing('--out', args.out):
        write_calibration(args.out, cal)
    print_fit_table(cal, out)
    print_link_table(cal, out)
    print_goodness(cal, out)
    out.write(f'wrote {args.out} ({len(samples)} samples)\n')


def run_estimate(args, out):
    cal = read_calibration(args.calibration)
    robot = Robot.from_file(args.urdf, gravity=cal.gravity, locked_joints=cal.locked_joints)
    dynamics = 'static' if args.dynamics == 'static' else 'full'
    estimator = WrenchEstimator(robot, cal, model=args.model, frame=args.frame,
                                force_only=args.force_only, max_condition=args.max_condition,
                                dynamics=dynamics,
                                # As the node publishes it when replaying its inputs.
                                moment_about='frame' if args.bag else 'ee')
    for name, reason in estimator.dropped.items():
        sys.stderr.write(f'warning: sensor {name} not used: {reason}\n')
    if cal.inertials_text():
        out.write(cal.inertials_text() + '\n')
    causal = args.causal or bool(args.bag)
    if causal:
        # The node's own pipeline brings rclpy (0.1 s of import): only these options use it.
        from torque_calib_ros.tools.replay import replay_messages, replay_samples, stream_of
    bandwidth = args.differentiation_bandwidth or (CAUSAL_BANDWIDTH if causal
                                                   else DEFAULT_BANDWIDTH)
    samples = None
    if args.bag:
        messages = read_messages(args.bag, robot.joint_names, estimator.sensor_names,
                                 args.joint_states_topic, args.gauges_topic,
                                 args.gauge_type)[0]
        stream = stream_of(estimator, cal, robot, bandwidth, not args.keep_faulty)
        replay = replay_messages(stream, messages)
        table = replay.table()
        notes = [f'{args.bag}: {stream.segments.segment + 1} joint stream segments, '
                 f'{stream.segments.jumps} position jumps, {stream.segments.gaps} time gaps; '
                 f'dynamics {estimator.dynamics}, causal filters at {bandwidth:g} Hz']
        notes += replay.lines()
    else:
        samples = read_samples(args.samples, robot.joint_names, estimator.sensor_names,
                               loads=False, extra=TRUTH_COLUMNS)
        check_limits(args.samples, samples, robot)
        if causal:
            stream = stream_of(estimator, cal, robot, bandwidth, not args.keep_faulty)
            replay = replay_samples(stream, samples)
            table = replay.table()
            segmentation = segment_rows(SegmentRule.of(robot), samples.stamp,
                                        samples.positions, samples.velocities)
            source = motion_source(samples, dynamics, estimator.loads.has_inertia,
                                   segmentation)
            notes = [motion_text(source, samples, bandwidth, zero_phase=False),
                     f'stamps and positions: {segmentation.text()}'] + replay.lines()
        else:
            motion = joint_motion_of(samples, dynamics, bandwidth, SegmentRule.of(robot),
                                     estimator.loads.has_inertia)
            notes = motion.lines()
            est = estimator.estimate_many(samples.positions, samples.readings,
                                          velocities=motion.velocities,
                                          accelerations=motion.accelerations)
            std = np.sqrt(np.clip(np.diagonal(est.covariance, axis1=1, axis2=2), 0.0, None))
            table = np.column_stack([samples.stamp, est.wrench, est.condition, std])
    notes += singular_rows(table[:, 7], args.max_condition)
    if samples is not None and cal.dynamics is not None:
        beyond = cal.dynamics.beyond_run(samples.positions, robot.joint_names)
        if beyond:
            notes.append(f'{beyond[0]} of {len(samples)} rows go beyond the joint ranges of the '
                         f"run the dynamics were identified on ({', '.join(beyond[1])}): the "
                         'identified model extrapolates there (record a run that covers them)')
    for line in notes:
        out.write(line + '\n')
    head = ['stamp', *WRENCH_COLUMNS, 'cond', *(f'std_{c}' for c in WRENCH_COLUMNS)]
    # Twelve digits: the file holds the node's wrench to 1e-9 N (estimate --bag).
    with writing('--out', args.out):
        write_atomic(args.out, format_blocks(head, table, ['%r'] + ['%.12g'] * 6 + ['%.4g']
                                             + ['%.3g'] * 6))
    about = (f'the {cal.ee_frame} origin' if args.frame == 'ee' or not args.bag
             else f'the {robot.base_frame} origin (as the node publishes it)')
    out.write(f'wrote {args.out}: {len(table)} wrenches ON the tool, model {estimator.model}, '
              f'{args.frame} axes, moment about {about}\n')
    if samples is not None and samples.extra is not None and args.frame == 'ee':
        reference = np.column_stack([samples.extra[c] for c in TRUTH_COLUMNS])
        error = table[:, 1:4] - reference[:, :3]
        error = error[np.isfinite(error).all(axis=1)]
        out.write(f'force RMS error against the true_* columns: {force_rms(error):.4f} N\n')


def singular_rows(conditions, max_condition):
    """
    Say how many rows were near a singularity (damped) and how bad the worst was.

    Most rows damped is rarely the arm: more often a calibration whose nominal frames do
    not match the URDF (a wrong frame makes every pose look singular).
    """
    conditions = np.asarray(conditions, dtype=float)
    conditions = conditions[np.isfinite(conditions)]
    damped = int(np.sum(conditions > max_condition))
    if not damped:
        return []
    lines = [f'{damped} of {len(conditions)} rows near a singularity (condition over '
             f'{max_condition:g}: damped, see the cond column), worst condition '
             f'{conditions.max():.4g}']
    if damped > len(conditions) / 2:
        sys.stderr.write(f'warning: most rows ({damped} of {len(conditions)}) were damped: '
                         "check that the calibration's nominal frames match the URDF's joint "
                         'axes, and that the arm was not held near a singularity\n')
    return lines


def run_nominal(args, out):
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


def check_limits(path, samples, robot):
    """Name the first row and column with a joint far outside its limits."""
    lower, upper = robot.position_limits()
    outside = np.argwhere((samples.positions < lower) | (samples.positions > upper))
    if outside.size:
        m, k = outside[0]
        try:
            robot.check_positions(samples.positions[m])
        except InputError as e:
            raise InputError(f'{path}: row {samples.file_rows()[m]}, column '
                             f'q:{robot.joint_names[k]}: {e}') from None


def run_simulate(args, out):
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


def positive(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}')
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f'must be a positive number, got {text}')
    return value


def not_negative(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}')
    if not (np.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f'must be zero or more, got {text}')
    return value


def _parser():
    p = OneLineParser(prog='torque_calib_ros', description=__doc__.split('\n')[0])
    sub = p.add_subparsers(dest='command', required=True, parser_class=OneLineParser)
    fit = sub.add_parser('fit', help='calibrate from static samples under a known weight')
    fit.add_argument('--urdf', required=True, help='robot URDF file')
    fit.add_argument('--sensors', required=True, help='sensor layout YAML')
    source = fit.add_mutually_exclusive_group(required=True)
    source.add_argument('--samples', help='samples CSV')
    source.add_argument('--bag', help='ROS 2 bag (mcap or sqlite3 directory) to take the '
                        'samples from')
    fit.add_argument('--out', required=True, type=output_file, help='calibration YAML to write')
    fit.add_argument('--gravity', type=gravity_vector, default=STANDARD_GRAVITY,
                     help='gravity in base coordinates, gx,gy,gz [m/s^2] (tilted mounts)')
    fit.add_argument('--model', choices=('auto',) + MODELS, default='auto')
    fit.add_argument('--no-link-gravity', action='store_true',
                     help="ignore the links' own weight (URDF inertials)")
    add_bag_arguments(fit)
    fit.add_argument('--link-inertia', choices=MODES, default='identify',
                     help="identify the links' mass and CoM with the sensors when the samples "
                     'can (unloaded plus the weight at two or more points), or keep the URDF')
    fit.add_argument('--mass-prior', type=float, default=DEFAULT_MASS_PRIOR,
                     help='one sigma of the prior on each link mass, relative to the URDF '
                     '(default %(default)s)')
    fit.add_argument('--com-prior', type=float, default=DEFAULT_COM_PRIOR,
                     help='one sigma of the prior on each link CoM coordinate [m] '
                     '(default %(default)s)')
    fit.set_defaults(run=run_fit)
    est = sub.add_parser('estimate', help='estimate the wrench on the tool for each sample',
                         description=ESTIMATE_HELP,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    est.add_argument('--urdf', required=True)
    est.add_argument('--calibration', required=True, help='calibration YAML from fit')
    inputs = est.add_mutually_exclusive_group(required=True)
    inputs.add_argument('--samples', help='samples CSV (load columns are ignored)')
    inputs.add_argument('--bag', help="ROS 2 bag of the estimator node's inputs (mcap or "
                        'sqlite3): replayed as the node, causal, as --causal; the output '
                        'reproduces its ee_wrench (moment about the origin of the output '
                        'frame, as it publishes)')
    est.add_argument('--joint-states-topic', default='/joint_states', help='with --bag')
    est.add_argument('--gauges-topic', default='/gauges', help='with --bag')
    est.add_argument('--gauge-type', choices=tuple(GAUGE_TYPES), default='array',
                     help="with --bag: as the node's gauge_type parameter")
    est.add_argument('--keep-faulty', action='store_true',
                     help='with --causal or --bag: as the node with exclude_faulty false')
    est.add_argument('--out', required=True, type=output_file, help='wrench CSV to write')
    est.add_argument('--frame', choices=FRAMES, default='ee',
                     help='axes of the output; the moment is about the ee origin in both')
    est.add_argument('--model', choices=MODELS + (NOMINAL,), default=None,
                     help='override the model chosen at calibration (nominal: the naive '
                     'baseline, each gauge as Ctz times the torque about its nominal axis)')
    est.add_argument('--force-only', action='store_true',
                     help='estimate the force only (moment at the ee origin assumed zero)')
    est.add_argument('--max-condition', type=condition_limit, default=DEFAULT_MAX_CONDITION,
                     help='damp the solution beyond this condition number')
    est.add_argument('--dynamics', choices=('full', 'static'), default='full',
                     help="full: the links' inertial loads too, from the v:/a: columns or, "
                     'without them, differentiated from positions over the stamps; static: '
                     'their weight only')
    est.add_argument('--differentiation-bandwidth', type=bandwidth, default=None,
                     metavar='HZ', help='bandwidth of the joint-motion filters (default '
                     f'{DEFAULT_BANDWIDTH:g}, or {CAUSAL_BANDWIDTH:g} with --causal as the '
                     'estimator node)')
    est.add_argument('--causal', action='store_true',
                     help='differentiate as the estimator node does, looking back only (with '
                     'its delay); by default a recording is filtered forward and backward, '
                     'with no delay')
    est.set_defaults(run=run_estimate)
    nom = sub.add_parser('nominal', help='a calibration for joint torques already calibrated: '
                         'each gauge = sign x the torque about its nominal axis, no fit')
    nom.add_argument('--urdf', required=True, help='robot URDF file')
    nom.add_argument('--sensors', required=True,
                     help="sensor layout YAML (sign: -1 for drivers that report the joint's "
                     "torque, e.g. Franka's tau_J)")
    nom.add_argument('--out', required=True, type=output_file, help='calibration YAML to write')
    nom.add_argument('--gravity', type=gravity_vector, default=STANDARD_GRAVITY,
                     help='gravity in base coordinates, gx,gy,gz [m/s^2] (tilted mounts)')
    nom.add_argument('--noise', type=positive, default=DEFAULT_NOISE,
                     help='one sigma of each torque reading [N m], written as its '
                     'residual_rms (default %(default)s)')
    nom.set_defaults(run=run_nominal)
    sim = sub.add_parser('simulate', help='samples from the simulated crosstalking arm')
    sim.add_argument('--urdf', required=True)
    sim.add_argument('--sensors', required=True)
    sim.add_argument('--kind', choices=('calibration', 'validation', 'motion'), required=True,
                     help='motion: a time series of joint sinusoids with pushes on the tool')
    sim.add_argument('--out', required=True, type=output_file, help='samples CSV to write')
    sim.add_argument('--poses', type=positive_count, default=100,
                     help='poses, or with --kind motion ticks (default %(default)s)')
    sim.add_argument('--max-force', type=not_negative, default=5.0,
                     help='validation and motion: pushes of 0 to this many N')
    sim.add_argument('--rate', type=positive, default=1000.0,
                     help='motion: ticks a second [Hz] (default %(default)s)')
    sim.add_argument('--peak-speed', type=not_negative, default=0.5,
                     help='motion: peak speed of every joint [rad/s] (default %(default)s)')
    sim.add_argument('--no-motion-columns', action='store_true',
                     help='motion: leave out the v: and a: columns (positions only)')
    sim.add_argument('--encoder-step', type=not_negative, default=0.0,
                     help='motion: quantise the written positions to this step [rad]')
    sim.add_argument('--encoder-noise', type=not_negative, default=0.0,
                     help='motion: white noise on the written positions, one sigma [rad]')
    sim.add_argument('--trajectory', help='motion: play this trajectory CSV (stamp, q:, v:, '
                     'a: columns, as plan --excitation writes) instead of sinusoids')
    sim.add_argument('--offset-nm', type=not_negative, default=0.0,
                     help='motion: a constant offset on every sensor [N m], random signs')
    sim.add_argument('--viscous-nm', type=not_negative, default=0.0,
                     help="motion: each joint's viscous friction on its sensor [N m s/rad]")
    sim.add_argument('--coulomb-nm', type=not_negative, default=0.0,
                     help="motion: each joint's Coulomb friction on its sensor [N m]")
    sim.add_argument('--load-kg', type=not_negative, default=0.5,
                     help='the calibration weight [kg] (default %(default)s)')
    sim.add_argument('--gravity', type=gravity_vector, default=STANDARD_GRAVITY)
    sim.add_argument('--seed', type=random_seed, default=1)
    sim.set_defaults(run=run_simulate)
    plan = sub.add_parser('plan', help='choose static calibration poses before taking data')
    plan_tool.add_arguments(plan, gravity_vector, STANDARD_GRAVITY)
    plan.set_defaults(run=plan_tool.run)
    ident = sub.add_parser('identify', help="the arm's dynamics (inertials, offsets, friction) "
                           'from a run of it moving, into a calibration')
    identify_tool.add_arguments(ident, bandwidth)
    ident.set_defaults(run=lambda args, out: identify_tool.run(args, out,
                                                               terminal_stages('identify')))
    report = sub.add_parser('report', help='a PNG that shows how good a calibration is')
    report_tool.add_arguments(report)
    report.set_defaults(run=report_tool.run)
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
