"""The `fit --bag` options, and the samples they extract (tools/bag.py does the reading)."""
from torque_calib_ros.core.files.samples import write_samples
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.nodes.calibrate_parameters import parameters as calibrate_parameters
from torque_calib_ros.nodes.plumbing.parameters import SYNC_PARAMETERS
from torque_calib_ros.tools.arguments import output_file, writing
from torque_calib_ros.tools.bag import GAUGE_TYPES, read_bag_samples


def _node_default(name):
    """Return the calibrate node's default, so a bag gives the samples the node would take."""
    specs = {s.name: s for s in calibrate_parameters() + SYNC_PARAMETERS}
    return specs[name].default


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
    for name, unit in (('still_velocity', 'rad/s'), ('still_time', 's'),
                       ('average_window', 's'), ('max_sync_error', 's')):
        bag.add_argument('--' + name.replace('_', '-'), type=float, default=_node_default(name),
                         help=f'as the parameter of the calibrate node [{unit}] '
                         '(default %(default)s)')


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
