"""
fit: a calibration from static samples under a known weight, from a samples file or a bag.

    python -m torque_calib_ros fit --urdf U --sensors S --samples CSV --out calibration.yaml
    python -m torque_calib_ros fit --urdf U --sensors S --bag PATH --out calibration.yaml

Prints the sensors' table, the links' weight (URDF against identified) and the goodness of
fit. With --bag the samples are the ones the calibrate node would have taken of the bag
(tools/bag.py), with its default still detection and pairing.
"""
from torque_calib_ros.core.calibration.capture import AVERAGE_WINDOW, STILL_TIME
from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.calibration.link_inertia import MODES
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.inputs import GAUGE_TYPES
from torque_calib_ros.core.estimation.pairing import MAX_SYNC_ERROR
from torque_calib_ros.core.estimation.sample_checks import MODELS
from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.files.samples import read_samples, write_samples
from torque_calib_ros.core.model.file_motion import refuse_moving
from torque_calib_ros.core.model.robot import STANDARD_GRAVITY
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.core.model.stillness import STILL_VELOCITY
from torque_calib_ros.core.sensor_model.calibration import DEFAULT_COM_PRIOR, DEFAULT_MASS_PRIOR
from torque_calib_ros.tools.arguments import (gravity_vector, output_file, robot_and_layout,
                                              terminal_stages, writing)
from torque_calib_ros.tools.bag import read_bag_samples

FULL_WRENCH, FORCE_ONLY = 6, 3
MM = 1e3   # per m
# The calibrate node's defaults, so that a bag gives the samples the node would take.
NODE_DEFAULTS = {'still_velocity': (STILL_VELOCITY, 'rad/s'), 'still_time': (STILL_TIME, 's'),
                 'average_window': (AVERAGE_WINDOW, 's'),
                 'max_sync_error': (MAX_SYNC_ERROR, 's')}


def add_parser(commands):
    p = commands.add_parser('fit', help='calibrate from static samples under a known weight')
    p.add_argument('--urdf', required=True, help='robot URDF file')
    p.add_argument('--sensors', required=True, help='sensor layout YAML')
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument('--samples', help='samples CSV')
    source.add_argument('--bag', help='ROS 2 bag (mcap or sqlite3 directory) to take the '
                        'samples from')
    p.add_argument('--out', required=True, type=output_file, help='calibration YAML to write')
    p.add_argument('--gravity', type=gravity_vector, default=STANDARD_GRAVITY,
                   help='gravity in base coordinates, gx,gy,gz [m/s^2] (tilted mounts)')
    p.add_argument('--model', choices=('auto',) + MODELS, default='auto')
    p.add_argument('--no-link-gravity', action='store_true',
                   help="ignore the links' own weight (URDF inertials)")
    add_bag_arguments(p)
    p.add_argument('--link-inertia', choices=MODES, default='identify',
                   help="identify the links' mass and CoM with the sensors when the samples "
                   'can (unloaded plus the weight at two or more points), or keep the URDF')
    p.add_argument('--mass-prior', type=float, default=DEFAULT_MASS_PRIOR,
                   help='one sigma of the prior on each link mass, relative to the URDF '
                   '(default %(default)s)')
    p.add_argument('--com-prior', type=float, default=DEFAULT_COM_PRIOR,
                   help='one sigma of the prior on each link CoM coordinate [m] '
                   '(default %(default)s)')
    p.set_defaults(run=run)


def add_bag_arguments(fit):
    bag = fit.add_argument_group('with --bag')
    bag.add_argument('--joint-states-topic', default='/joint_states')
    bag.add_argument('--gauges-topic', default='/gauges')
    bag.add_argument('--gauge-type', choices=tuple(GAUGE_TYPES), default='array',
                     help='Float64MultiArray in the sensor file order, or JointState efforts '
                     'by name (as the nodes)')
    bag.add_argument('--loads', help='loads.yaml: segments: [{start, end, load_kg, load_com}] '
                     'in header-stamp seconds (default: the load_mass / load_com changes of '
                     'the calibrate node recorded on /parameter_events)')
    bag.add_argument('--calibrate-node', default='/calibrate',
                     help='whose parameter events give the loads (default %(default)s)')
    bag.add_argument('--samples-out', type=output_file,
                     help='also write the extracted samples CSV')
    for name, (default, unit) in NODE_DEFAULTS.items():
        bag.add_argument('--' + name.replace('_', '-'), type=float, default=default,
                         help=f'as the parameter of the calibrate node [{unit}] '
                         '(default %(default)s)')


def run(args, out):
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


def samples_from_bag(args, robot, layout, out):
    found = read_bag_samples(args.bag, robot.joint_names, layout.names,
                             args.joint_states_topic, args.gauges_topic, args.gauge_type,
                             args.loads, args.calibrate_node, args.still_velocity,
                             args.still_time, args.average_window, args.max_sync_error,
                             SegmentRule.of(robot))
    drops = ', '.join(f'{n} {k}' for k, n in found.drops.items())
    out.write(f'{args.bag}: {found.still_periods} still periods, {len(found.samples)} used; '
              f'dropped {found.straddling} during which the load changed'
              + (f', {found.unknown} before the first recorded load' if found.unknown else '')
              + (f'; unusable messages: {drops}' if drops else '') + '\n')
    if args.samples_out:
        with writing('--samples-out', args.samples_out):
            write_samples(args.samples_out, found.samples, robot.joint_names, layout.names)
        out.write(f'wrote {args.samples_out} ({len(found.samples)} samples)\n')
    return found.samples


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
    out.write(f'model: {cal.model} (held-out force RMS (per axis): {held or "n/a"})\n')
    usable = sum(s.identifiable for s in cal.sensors)
    if usable < FULL_WRENCH:
        out.write(f'warning: {usable} identifiable sensors: a full wrench needs {FULL_WRENCH}; '
                  f'estimate --force-only needs {FORCE_ONLY}\n')


def _mm(vector):
    return '(' + ', '.join(f'{MM * v:.1f}' for v in vector) + ')'


def print_link_table(cal, out):
    """Per link: URDF vs identified mass and CoM, then what the data leave undetermined."""
    inertia = cal.link_inertia
    if inertia is None:
        return
    out.write(f'link inertials: {inertia.note}\n')
    if inertia.source == 'identified':
        out.write(f'{"link":<18}{"URDF kg":>9}{"identified kg":>20}  '
                  f'{"URDF CoM mm":<24}identified CoM mm (+- one sigma)\n')
        for k in inertia.links:
            mass = f'{k.mass:.3f} +- {k.mass_std:.3f}'
            out.write(f'{k.link:<18}{k.urdf_mass:>9.3f}{mass:>20}  {_mm(k.urdf_com):<24}'
                      f'{_mm(k.com)} +- {_mm(k.com_std)}\n')
    for weak in inertia.weak:
        out.write(f'  not determined by the data: {weak.text()}\n')


def print_goodness(cal, out):
    fitness = cal.goodness_of_fit
    if not fitness:
        return
    prefix = 'warning: ' if fitness['mismatch'] else 'fit: '
    out.write(prefix + fitness['summary'] + '\n')
