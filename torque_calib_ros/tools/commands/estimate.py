"""
estimate: the wrench on the tool for each sample of a file, or a bag replayed as the node.

    python -m torque_calib_ros estimate --urdf U --calibration C --samples CSV --out wrench.csv
    python -m torque_calib_ros estimate --urdf U --calibration C --bag PATH --out wrench.csv

A file is estimated at once (estimate_many, zero-phase joint motion); --causal and --bag go
through tools/replay.py, the estimator node's pipeline (its fault monitor included).
"""
import argparse
from dataclasses import replace
import os
import sys

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.estimation.inputs import GAUGE_TYPES
from torque_calib_ros.core.estimation.momentum import (DEFAULT_ESTIMATOR_BANDWIDTH, ESTIMATORS,
                                                       INVERSE_DYNAMICS)
from torque_calib_ros.core.estimation.sample_checks import FRAMES, MODELS, NOMINAL
from torque_calib_ros.core.estimation.weighted_solve import DEFAULT_MAX_CONDITION
from torque_calib_ros.core.files.atomic import write_atomic
from torque_calib_ros.core.files.calibration_file import read_calibration
from torque_calib_ros.core.files.samples import format_blocks, read_samples
from torque_calib_ros.core.model.file_motion import joint_motion_of, motion_source, motion_text
from torque_calib_ros.core.model.joint_motion import CAUSAL_BANDWIDTH, DEFAULT_BANDWIDTH
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.model.segments import segment_rows, SegmentRule
from torque_calib_ros.core.session.settings import Settings
from torque_calib_ros.core.session.step_test import STEP_FORCE
from torque_calib_ros.tools.arguments import (bandwidth, number, output_file, terminal_stages,
                                              writing)
from torque_calib_ros.tools.bag import read_messages, session_records
from torque_calib_ros.tools.replay import (pipeline_of, replay_messages, replay_samples,
                                           session_pipeline)
from torque_calib_ros.tools.validation import TRUTH_COLUMNS, WRENCH_COLUMNS

# A CSV this large (about 40 000 rows of a 6-joint arm) takes estimate past about 2 s: it
# says its stages on a terminal.
LONG_CSV = 25e6   # bytes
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
with its default parameters (--estimator: its estimator parameter); a withheld or dropped
sample gives a row of NaN. They say each output's delay for a contact step.
"""


def condition_limit(text):
    value = number(text)
    if not value >= 1.0:
        raise argparse.ArgumentTypeError(f'must be at least 1, got {text}')
    return value


def add_parser(commands):
    p = commands.add_parser('estimate', help='estimate the wrench on the tool for each sample',
                            description=ESTIMATE_HELP,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--urdf', required=True)
    p.add_argument('--calibration', required=True, help='calibration YAML from fit')
    inputs = p.add_mutually_exclusive_group(required=True)
    inputs.add_argument('--samples', help='samples CSV (load columns are ignored)')
    inputs.add_argument('--bag', help="ROS 2 bag of the estimator node's inputs (mcap or "
                        'sqlite3): replayed as the node, causal, as --causal; the output '
                        'reproduces its ee_wrench (moment about the origin of the output '
                        'frame, as it publishes)')
    p.add_argument('--joint-states-topic', default='/joint_states', help='with --bag')
    p.add_argument('--gauges-topic', default='/gauges', help='with --bag')
    p.add_argument('--gauge-type', choices=tuple(GAUGE_TYPES), default='array',
                   help="with --bag: as the node's gauge_type parameter")
    p.add_argument('--session-topic', default=None,
                   help="with --bag: the estimator's ~/session topic (default: the one "
                   'ending in /session): its settings, zero, payload and parameter changes '
                   'are replayed where the node made them')
    p.add_argument('--keep-faulty', action='store_true',
                   help='with --causal or --bag: as the node with exclude_faulty false')
    p.add_argument('--out', required=True, type=output_file, help='wrench CSV to write')
    p.add_argument('--frame', choices=FRAMES, default='ee',
                   help='axes of the output; the moment is about the ee origin in both')
    p.add_argument('--model', choices=MODELS + (NOMINAL,), default=None,
                   help='override the model chosen at calibration (nominal: the naive '
                   'baseline, each gauge as Ctz times the torque about its nominal axis)')
    p.add_argument('--force-only', action='store_true',
                   help='estimate the force only (moment at the ee origin assumed zero)')
    p.add_argument('--max-condition', type=condition_limit, default=DEFAULT_MAX_CONDITION,
                   help='damp the solution beyond this condition number')
    p.add_argument('--dynamics', choices=('full', 'static'), default='full',
                   help="full: the links' inertial loads too, from the v:/a: columns or, "
                   'without them, differentiated from positions over the stamps; static: '
                   'their weight only')
    p.add_argument('--differentiation-bandwidth', type=bandwidth, default=None,
                   metavar='HZ', help='bandwidth of the joint-motion filters (default '
                   f'{DEFAULT_BANDWIDTH:g}, or {CAUSAL_BANDWIDTH:g} with --causal as the '
                   'estimator node)')
    p.add_argument('--causal', action='store_true',
                   help='differentiate as the estimator node does, looking back only (with '
                   'its delay); by default a recording is filtered forward and backward, '
                   'with no delay')
    p.add_argument('--estimator', choices=ESTIMATORS, default=None,
                   help="with --causal, or a bag without a session: the node's estimator "
                   f'parameter (default {INVERSE_DYNAMICS}; core/estimation/momentum.py)')
    p.add_argument('--estimator-bandwidth', type=bandwidth, default=None, metavar='HZ',
                   help="the consistent and observer estimators' filter bandwidth "
                   f'(default {DEFAULT_ESTIMATOR_BANDWIDTH:g})')
    p.set_defaults(run=run)


def long_input(args):
    """Whether the input takes estimate past about 2 s: a bag, or a CSV of LONG_CSV bytes."""
    try:
        return bool(args.bag) or os.path.getsize(args.samples) > LONG_CSV
    except OSError:   # read_samples says what is wrong with the path
        return False


def estimator_settings(args):
    """Return (given, the node's Settings) with --estimator and --estimator-bandwidth."""
    given = args.estimator is not None or args.estimator_bandwidth is not None
    if given and not (args.causal or args.bag):
        raise InputError("--estimator and --estimator-bandwidth are the estimator node's: "
                         'give --causal too (the default estimate filters forward and '
                         'backward, with no delay to trade)')
    settings = Settings()
    return given, replace(settings, stream=replace(
        settings.stream, estimator=args.estimator or settings.stream.estimator,
        estimator_bandwidth=args.estimator_bandwidth or settings.stream.estimator_bandwidth))


def step_lines(pipeline):
    """Say each output's response to a contact step at the replayed stream's rate."""
    try:
        interval, responses = pipeline.step_response(pipeline.steps.interval())
    except InputError as e:
        return [f'no step test: {e}']
    s = pipeline.settings.stream
    what = (s.estimator if s.estimator == INVERSE_DYNAMICS
            else f'{s.estimator} at {s.estimator_bandwidth:g} Hz')
    lines = []
    for name, r in responses.items():
        filters = (what if name == 'ee_wrench' else f'{what}, then first-order at '
                   f'{pipeline.settings.contact.filter_cutoff:g} Hz')
        lines.append(f'{name} ({filters}), a {STEP_FORCE:g} N contact step at the '
                     f"stream's {1.0 / interval:.4g} Hz: {r.text()}")
    return lines


def run(args, out):
    stage = (terminal_stages('estimate') if long_input(args) else None) or (lambda text: None)
    chosen, settings = estimator_settings(args)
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
    bandwidth = args.differentiation_bandwidth or (CAUSAL_BANDWIDTH if causal
                                                   else DEFAULT_BANDWIDTH)
    samples = None
    if args.bag:
        stage(f"replaying {args.bag} through the node's pipeline")
        table, notes, estimator = replay_bag(args, robot, cal, estimator, bandwidth,
                                             settings, chosen)
    else:
        stage(f'reading {args.samples}')
        samples = read_samples(args.samples, robot.joint_names, estimator.sensor_names,
                               loads=False, extra=TRUTH_COLUMNS)
        check_limits(args.samples, samples, robot)
        stage(f'{len(samples)} rows: the joint motion, then the wrench of each')
        if causal:
            stream = pipeline_of(estimator, cal, robot, bandwidth, not args.keep_faulty,
                                 settings)
            replay = replay_samples(stream, samples)
            table = replay.table(filtered=True)
            segmentation = segment_rows(SegmentRule.of(robot), samples.stamp,
                                        samples.positions, samples.velocities)
            source = motion_source(samples, dynamics, estimator.loads.has_inertia,
                                   segmentation)
            notes = ([motion_text(source, samples, bandwidth, zero_phase=False),
                      f'stamps and positions: {segmentation.text()}'] + replay.lines()
                     + step_lines(stream))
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
    formats = ['%r'] + ['%.12g'] * 6 + ['%.4g'] + ['%.3g'] * 6
    if table.shape[1] > len(head):   # the node's: what ee_wrench_filtered showed beside
        head += [f'filtered_{c}' for c in WRENCH_COLUMNS]
        formats += ['%.12g'] * 6
    # Twelve digits: the file holds the node's wrench to 1e-9 N (estimate --bag).
    stage(f'writing {args.out}')
    with writing('--out', args.out):
        write_atomic(args.out, format_blocks(head, table, formats))
    about = (f'the {cal.ee_frame} origin' if args.frame == 'ee' or not args.bag
             else f'the {robot.base_frame} origin (as the node publishes it)')
    out.write(f'wrote {args.out}: {len(table)} wrenches ON the tool, model {estimator.model}, '
              f'{estimator.frame} axes, moment about {about}\n')
    if samples is not None and samples.extra is not None and args.frame == 'ee':
        reference = np.column_stack([samples.extra[c] for c in TRUTH_COLUMNS])
        error = table[:, 1:4] - reference[:, :3]
        error = error[np.isfinite(error).all(axis=1)]
        out.write('force RMS (per axis) error against the true_* columns: '
                  f'{force_rms(error):.4f} N\n')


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


def replay_bag(args, robot, cal, estimator, bandwidth, settings, chosen):
    """
    Replay a bag as the node: -> (table with the filtered wrench, notes, the estimator).

    With the node's ~/session records in the bag, its recorded settings and every change
    (zero, payload, parameters) are replayed where it made them, and the estimator is made
    with the options it ran with; without them, as a node with its default parameters.
    """
    messages = read_messages(args.bag, robot.joint_names, estimator.sensor_names,
                             args.joint_states_topic, args.gauges_topic, args.gauge_type)[0]
    records = session_records(args.bag, args.session_topic)
    if records and chosen:
        raise InputError(f"{args.bag}: the node's session is recorded, and its estimator with "
                         'it: --estimator and --estimator-bandwidth would not replay the node')
    if records:
        pipeline, notes = session_pipeline(robot, cal, args.calibration, records,
                                           not args.keep_faulty, args.max_condition)
        estimator = pipeline.estimator
        bandwidth = pipeline.settings.stream.bandwidth
    else:
        pipeline = pipeline_of(estimator, cal, robot, bandwidth, not args.keep_faulty,
                               settings)
        notes = [f'{args.bag}: no estimator session recorded (~/session): replayed with the '
                 "node's default parameters, no zero or payload"]
    replay = replay_messages(pipeline, messages, records)
    segments = pipeline.stream.segments
    notes.append(f'{args.bag}: {segments.segment + 1} joint stream segments, '
                 f'{segments.jumps} position jumps, {segments.gaps} time gaps; '
                 f'dynamics {estimator.dynamics}, causal filters at {bandwidth:g} Hz')
    return replay.table(filtered=True), notes + replay.lines() + step_lines(pipeline), estimator
