"""
demo: sim -> calibrate -> estimator over DDS on this machine, ending with an accuracy table.

1. `plan` chooses the calibration poses (poses.yaml); the sim (arm mounted tilted 20 deg,
   gauges with Table 1 crosstalk) plays that operator's calibration session; the calibrate
   node auto-captures still periods; the sim sets its
   load_mass/load_com over the parameter service when it hangs the weight.
2. ~/compute fits and writes the calibration YAML.
3. Two estimator nodes of the compliance model, one with dynamics full (the links'
   inertial loads taken out), one static (their weight only), run while the sim pushes the
   tool with known 0-5 N forces, first still, then while every joint sways on a 0.3 Hz
   sinusoid at 0.5 and at 1 rad/s peak speed (one sway per speed without contact: the
   phantom force); their ee_wrench is compared with sim/true_wrench. The naive estimate
   (each gauge read as Ctz times the torque about its nominal axis, J in the nominal joint
   frames: what the paper improves on), the paper's actual_frame model and the compliance
   model are also computed in this process, both ways: the recorded inputs replayed through
   the estimator node's pipeline, as estimate --bag replays a bag.

The gauges go out as stamped sensor_msgs/JointState (gauge_type joint_state), so every
ee_wrench is matched to the true wrench of its own gauge sample. The full-dynamics
estimator runs its fault monitor as a user would (exclude_faulty true) and the demo counts
its fault warnings, which on this healthy arm should be none; the static one's only
reports (exclude_faulty false): it would rightly withhold the estimate while the arm moves,
and the table measures it. Everything runs in a private ROS domain with discovery on this
host only.
"""
import argparse
import os
import sys
import tempfile

from torque_calib_ros.core.calibration.report import report_path
from torque_calib_ros.tools.arguments import (OneLineParser, output_folder, positive_count,
                                              random_seed)
from torque_calib_ros.tools.demo.processes import claim_domain, private_domain, Timeout
from torque_calib_ros.tools.demo.runner import Demo
from torque_calib_ros.tools.demo.settings import (DemoError, EXIT_FAILED, EXIT_INTERRUPTED,
                                                  MOVING_POSES, POSES_PER_LOAD, TIME_LIMIT,
                                                  VALIDATION_POSES)
from torque_calib_ros.tools.demo.tables import format_table


def parse_args(argv):
    doc = __doc__.strip().splitlines()
    parser = OneLineParser(prog='demo', description=doc[0], epilog='\n'.join(doc[2:]),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=output_folder, help='directory for the calibration, '
                        'journal and logs (default: a new temporary directory, kept)')
    parser.add_argument('--poses-per-load', type=positive_count, default=POSES_PER_LOAD,
                        help='calibration poses per load: the plan has three times as many '
                        '(default %(default)s)')
    parser.add_argument('--validation-poses', type=positive_count, default=VALIDATION_POSES,
                        help='validation pushes on the still arm (default %(default)s)')
    parser.add_argument('--moving-poses', type=positive_count, default=MOVING_POSES,
                        help='validation pushes while the arm sways, per speed (default '
                        '%(default)s)')
    parser.add_argument('--seed', type=random_seed, default=0, help='sim random seed')
    parser.add_argument('--time-limit', type=float, default=TIME_LIMIT,
                        help='give up after this many seconds (default %(default)s)')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID to use (default: a free one, whatever the '
                        'environment says, so the demo never talks to a real robot)')
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    out = args.out or tempfile.mkdtemp(prefix='torque_calib_demo.')
    os.makedirs(out, exist_ok=True)
    out = os.path.abspath(out)
    try:
        domain, lock = (args.domain_id, None) if args.domain_id is not None else claim_domain()
    except Timeout as e:
        print(f'demo: FAILED: {e}', file=sys.stderr)
        return EXIT_FAILED
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    private_domain()
    print(f'demo: ROS_DOMAIN_ID {domain} (discovery on this host only), files in {out}',
          flush=True)
    demo = Demo(out, args.poses_per_load, args.validation_poses, args.seed, args.time_limit,
                lambda text: print(text, flush=True), args.moving_poses)
    try:
        result = demo.run()
    except (DemoError, Timeout) as e:
        print(f'demo: FAILED: {e} (logs in {out})', file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f'demo: interrupted (logs in {out})', file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        demo.stop_all()
        if lock is not None:
            lock.close()
    print()
    print(format_table(result))
    print()
    print(f'calibration: {demo.calibration_file}, report: {report_path(demo.calibration_file)}')
    print(f'planned poses: {demo.poses_file}')
    print(f'samples journal: {demo.journal_file}; node logs: {out}/*.log')
    return 0
