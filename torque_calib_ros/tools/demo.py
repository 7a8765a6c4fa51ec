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
   model are also computed in this process on the same recorded data, both ways.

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
import re
import sys
import tempfile
import time

from geometry_msgs.msg import WrenchStamped
import numpy as np
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from torque_calib_ros.core.calibration.pose_planning import plan_poses
from torque_calib_ros.core.calibration.poses_file import write_poses
from torque_calib_ros.core.calibration.report import report_path
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.sample_checks import MODELS, NOMINAL
from torque_calib_ros.core.files.calibration_file import read_calibration
from torque_calib_ros.core.model.joint_motion import CAUSAL_BANDWIDTH, joint_motion
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes.plumbing.messages import GaugeReader, JointStateReader
from torque_calib_ros.nodes.plumbing.package_files import bundled_file
from torque_calib_ros.nodes.plumbing.robot_description import ROBOT_DESCRIPTION_QOS
from torque_calib_ros.nodes.sim import (parse_phase, PHASE_QOS, PHASE_TOPIC, ROUTINE_TOPIC,
                                        TRUE_WRENCH_TOPIC)
from torque_calib_ros.sim.routine import mount_gravity, MOUNT_TILT, MOVING, STILL
from torque_calib_ros.sim.truth import CALIBRATION_BAR
from torque_calib_ros.tools.arguments import (OneLineParser, output_folder, positive_count,
                                              random_seed)
from torque_calib_ros.tools.orchestrate import (claim_domain, NodeProcess, private_domain, Session,
                                                Timeout)
from torque_calib_ros.tools.validation import phase_errors, Phases

POSES_PER_LOAD = 30
LOAD_KG = 0.5
VALIDATION_POSES = 12
MOVING_POSES = 3           # pushes per speed while the arm sways (after one without contact)
MOVING_SPEEDS = (0.5, 1.0)   # rad/s, peak joint speed of the sways
TIME_LIMIT = 420.0         # s, the whole demo
STARTUP_TIMEOUT = 30.0     # s for a node process to come up
SERVICE_TIMEOUT = 60.0     # s for ~/compute (a fit takes about a second)
# Fast operator: short moves and dwells; the calibrate node's still_time and
# average_window fit inside the dwell.
MOVE_TIME = 0.4
DWELL_TIME = 0.5
STILL_TIME = 0.25
AVERAGE_WINDOW = 0.2
RAMP_TIME = 2.0
# Offline estimates (three models, two dynamics, in this process) use at most this many
# validation ticks per phase.
OFFLINE_TICKS = 1000
# The estimator nodes: (model, dynamics) by name; the name is also the ee_wrench topic suffix.
NODES = {'compliance': ('compliance', 'full'), 'compliance_static': ('compliance', 'static')}
# Offline rows of the table: every model with the full dynamics, the two models of the
# paper and beyond it with the static one too.
OFFLINE = [(NOMINAL, 'full')] + [(m, 'full') for m in MODELS] + [(m, 'static') for m in MODELS]
PROGRESS_EVERY = 10        # print every n-th calibration sample line
MS = 1e3
NS = 1_000_000_000
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130   # 128 + SIGINT, as a shell reports Ctrl-C


class DemoError(Exception):
    """The demo could not finish; the message is the one-line reason."""


class Recorder:
    """What the demo hears during validation, keyed by stamp (nanoseconds)."""

    def __init__(self, session, sensor_names, joint_names, ee_topics):
        node = session.node
        self.joints = JointStateReader(joint_names)
        self.gauge_reader = GaugeReader(sensor_names, 'joint_state')
        self.routine = []
        self.recording = False
        self.positions, self.velocities, self.gauges, self.truth = {}, {}, {}, {}
        self.phases = Phases()
        self.outputs = {model: [] for model in ee_topics}
        self.heard = dict.fromkeys(ee_topics, 0)   # outputs before recording too
        node.create_subscription(String, ROUTINE_TOPIC, self._routine,
                                 ROBOT_DESCRIPTION_QOS)
        node.create_subscription(String, PHASE_TOPIC,
                                 lambda msg: self.phases.add(*parse_phase(msg.data)), PHASE_QOS)
        node.create_subscription(JointState, 'joint_states', self._joint_state,
                                 qos_profile_sensor_data)
        node.create_subscription(JointState, 'gauges', self._gauge, qos_profile_sensor_data)
        node.create_subscription(WrenchStamped, TRUE_WRENCH_TOPIC, self._truth,
                                 qos_profile_sensor_data)
        for model, topic in ee_topics.items():
            node.create_subscription(WrenchStamped, topic,
                                     lambda msg, model=model: self._output(model, msg),
                                     qos_profile_sensor_data)

    def _routine(self, msg):
        self.routine.append(msg.data)
        self.recording = msg.data == 'validation running'

    @staticmethod
    def _key(stamp):
        return stamp.sec * NS + stamp.nanosec

    def _joint_state(self, msg):
        if self.recording:
            read = self.joints.read(msg)
            if read is not None:   # None: a message that only updated some joints
                key = self._key(msg.header.stamp)
                self.positions[key], self.velocities[key] = read

    def _gauge(self, msg):
        if self.recording:
            self.gauges[self._key(msg.header.stamp)] = self.gauge_reader.read(msg)[0]

    def _truth(self, msg):
        if self.recording:
            self.truth[self._key(msg.header.stamp)] = wrench_list(msg)

    def _output(self, model, msg):
        self.heard[model] += 1
        if self.recording:
            self.outputs[model].append((self._key(msg.header.stamp), wrench_list(msg),
                                        msg.header.frame_id, time.time()))


def wrench_list(msg):
    f, m = msg.wrench.force, msg.wrench.torque
    return [f.x, f.y, f.z, m.x, m.y, m.z]


def common_ticks(recorder, seed):
    """
    Pick the validation ticks heard completely (inputs, truth, every node's output).

    At most OFFLINE_TICKS of each evaluated phase, drawn at random; every column uses them.
    """
    ticks = set(recorder.positions) & set(recorder.gauges) & set(recorder.truth)
    outputs = {model: {t: w for t, w, _, _ in out} for model, out in recorder.outputs.items()}
    for by_stamp in outputs.values():
        ticks &= set(by_stamp)
    rng = np.random.default_rng(seed)
    chosen = []
    for phase in recorder.phases.evaluated():
        mine = sorted(t for t in ticks if recorder.phases.of(t) == phase)
        if len(mine) > OFFLINE_TICKS:
            mine = rng.choice(mine, OFFLINE_TICKS, replace=False).tolist()
        chosen += mine
    return sorted(chosen), outputs


def recorded_motion(recorder):
    """
    Joint velocities and accelerations by stamp, as an estimator node gets them.

    The velocities as recorded (differentiated when the joint states had none), the
    accelerations from the nodes' filter run over the whole recorded stream.
    """
    stamps = sorted(recorder.positions)
    velocities = [recorder.velocities[t] for t in stamps]
    v, a = joint_motion(np.array(stamps) / NS, [recorder.positions[t] for t in stamps],
                        None if any(x is None for x in velocities) else velocities,
                        CAUSAL_BANDWIDTH)
    return {t: (v[k], a[k]) for k, t in enumerate(stamps)}


def force_errors(recorder, ticks, estimators, outputs):
    """Force errors against the truth: offline per estimator, and of each node's output."""
    motion = recorded_motion(recorder)
    offline = {name: [] for name in estimators}
    online = {model: [] for model in outputs}
    for t in ticks:
        truth = np.asarray(recorder.truth[t][:3])
        v, a = motion[t]
        for name, estimator in estimators.items():
            wrench = estimator.estimate(recorder.positions[t], recorder.gauges[t],
                                        velocities=v, accelerations=a).wrench
            offline[name].append(wrench[:3] - truth)
        for model, by_stamp in outputs.items():
            online[model].append(np.asarray(by_stamp[t][:3]) - truth)
    return offline, online


def rate_statistics(recorder, model, ee_frame):
    """Output rate, frame ids and latency of one estimator node over the validation."""
    outputs = recorder.outputs[model]
    latency = [received - t / NS for t, _, _, received in outputs]
    stamps = sorted(recorder.truth)
    duration = (stamps[-1] - stamps[0]) / NS if len(stamps) > 1 else float('nan')
    return {'count': len(outputs), 'rate': len(outputs) / duration,
            'wrong_frames': sorted({frame for _, _, frame, _ in outputs if frame != ee_frame}),
            'gauge_rate': len(recorder.gauges) / duration,
            'latency_p50': float(np.percentile(latency, 50)) * MS if latency else float('nan'),
            'latency_p99': float(np.percentile(latency, 99)) * MS if latency else float('nan')}


class LogFollower:
    """New lines of a node's log that match a pattern."""

    def __init__(self, process, pattern):
        self.process, self.pattern, self.seen = process, re.compile(pattern), 0

    def new_lines(self):
        lines = [line for line in self.process.log().splitlines() if self.pattern.search(line)]
        fresh, self.seen = lines[self.seen:], len(lines)
        return fresh


class Demo:

    def __init__(self, out_dir, poses_per_load, validation_poses, seed, time_limit, say,
                 moving_poses=MOVING_POSES):
        self.out = out_dir
        self.poses_per_load, self.validation_poses, self.seed = (poses_per_load,
                                                                 validation_poses, seed)
        self.moving_poses = moving_poses
        self.start = time.monotonic()
        self.deadline = self.start + time_limit
        self.say = say
        self.processes = []
        self.calibration_file = os.path.join(out_dir, 'calibration.yaml')
        self.journal_file = os.path.join(out_dir, 'calibration.samples.csv')
        self.poses_file = os.path.join(out_dir, 'poses.yaml')
        self.urdf_file = bundled_file('urdf', 'arm6.urdf')
        self.sensors_file = bundled_file('config', 'sensors.yaml')

    def remaining(self, cap):
        left = self.deadline - time.monotonic()
        if left <= 0:
            raise DemoError('time limit reached')
        return min(cap, left)

    def log(self, text):
        self.say(f'[{time.monotonic() - self.start:6.1f} s] {text}')

    def launch(self, module, name, parameters, ros_args=()):
        process = NodeProcess(module, os.path.join(self.out, f'{name}.log'), parameters,
                              ros_args=('-r', f'__node:={name}', *ros_args))
        self.processes.append(process)
        return process

    def stop_all(self):
        for process in reversed(self.processes):
            process.stop()

    def run(self):
        gravity = list(mount_gravity(MOUNT_TILT))
        self.log(f'mount tilted {MOUNT_TILT:g} deg about base x: the calibrate node gets '
                 f'gravity {np.round(gravity, 4).tolist()} (base coordinates)')
        with Session('demo') as session:
            layout = load_layout(self.sensors_file)
            robot = Robot.from_file(self.urdf_file)
            topics = {name: f'ee_wrench_{name}' for name in NODES}
            recorder = Recorder(session, layout.names, robot.joint_names, topics)
            self.plan(layout, gravity)
            calibrate = self.launch('nodes.calibrate', 'calibrate', {
                'sensors_file': self.sensors_file, 'output_file': self.calibration_file,
                'journal_file': self.journal_file, 'gravity': gravity,
                'still_time': STILL_TIME, 'average_window': AVERAGE_WINDOW,
                'gauge_type': 'joint_state'})
            sim = self.launch('nodes.sim', 'sim', {
                'routine': 'calibration', 'calibrate_node': 'calibrate',
                'mount_tilt': MOUNT_TILT, 'gauge_type': 'joint_state', 'seed': self.seed,
                'poses_per_load': self.poses_per_load, 'move_time': MOVE_TIME,
                'dwell_time': DWELL_TIME, 'validation_poses': self.validation_poses,
                'moving_poses': self.moving_poses, 'moving_speeds': list(MOVING_SPEEDS),
                'ramp_time': RAMP_TIME, 'load_mass': LOAD_KG, 'poses_file': self.poses_file})
            self.calibrate_phase(session, recorder, calibrate)
            calibration = self.compute(session, calibrate)
            estimators = {name: self.launch('nodes.estimator', f'estimator_{name}', {
                'calibration_file': self.calibration_file, 'model': NODES[name][0],
                'dynamics': NODES[name][1], 'exclude_faulty': NODES[name][1] == 'full',
                'gauge_type': 'joint_state'}, ros_args=('-r', f'ee_wrench:={topic}'))
                for name, topic in topics.items()}
            self.estimator_logs = {name: p.log_path for name, p in estimators.items()}
            for process in estimators.values():
                process.wait_for_log('wrench ON the tool', self.remaining(STARTUP_TIMEOUT))
            # Discovery takes a moment: validate once every estimator's output gets here.
            session.spin_until(lambda: all(recorder.heard.values()),
                               self.remaining(STARTUP_TIMEOUT), 'ee_wrench from every estimator')
            self.validate(session, recorder, sim)
            self.stop_all()
        return results(self.urdf_file, self.seed, calibration, recorder, self.estimator_logs)

    def plan(self, layout, gravity):
        robot = Robot.from_file(self.urdf_file, gravity=gravity)
        plan = plan_poses(robot, layout, 3 * self.poses_per_load, LOAD_KG, CALIBRATION_BAR,
                          seed=self.seed)
        write_poses(self.poses_file, plan, robot, LOAD_KG)
        self.log(f'plan: {len(plan.poses)} poses in {self.poses_file}, weight moved '
                 f'{plan.load_moves} times')

    def calibrate_phase(self, session, recorder, calibrate):
        self.log(f'calibration routine: the {3 * self.poses_per_load} planned static poses '
                 f'(unloaded, then {LOAD_KG:g} kg at two points); the calibrate node '
                 'auto-captures each still period')
        progress = LogFollower(calibrate, r'sample \d+ \(load|load now|resumed')

        def done():
            for line in progress.new_lines():
                text = line.split(']: ', 1)[-1]
                number = re.match(r'sample (\d+)', text)
                if number is None or int(number.group(1)) % PROGRESS_EVERY == 0:
                    self.log(f'calibrate: {text}')
            if not calibrate.alive():
                raise DemoError(f'the calibrate node exited (log: {calibrate.log_path})')
            return 'calibration done' in recorder.routine

        session.spin_until(done, self.remaining(TIME_LIMIT), 'the calibration routine')

    def compute(self, session, calibrate):
        client = session.node.create_client(Trigger, '/calibrate/compute')
        answer = session.call(client, Trigger.Request(), self.remaining(SERVICE_TIMEOUT))
        for line in answer.message.splitlines():
            self.log(f'compute: {line}')
        if not answer.success:
            raise DemoError(f'~/compute refused: {answer.message.splitlines()[0]}')
        calibrate.stop()
        return read_calibration(self.calibration_file)

    def validate(self, session, recorder, sim):
        speeds = ' and '.join(f'{v:g}' for v in MOVING_SPEEDS)
        self.log(f'validation routine: {self.validation_poses} pushes ramped 0 -> 5 N -> 0 '
                 f'on the still tool, then at {speeds} rad/s peak joint speed one sway '
                 f'without contact and {self.moving_poses} with a push each; two estimator '
                 'nodes (dynamics full, static) publish ee_wrench')
        client = session.node.create_client(SetParameters, '/sim/set_parameters')
        request = SetParameters.Request(
            parameters=[Parameter('routine', value='validation').to_parameter_msg()])
        answer = session.call(client, request, self.remaining(SERVICE_TIMEOUT))
        if not all(r.successful for r in answer.results):
            raise DemoError('the sim refused routine:=validation')

        def done():
            if not sim.alive():
                raise DemoError(f'the sim exited (log: {sim.log_path})')
            return 'validation done' in recorder.routine

        session.spin_until(done, self.remaining(TIME_LIMIT), 'the validation routine')
        self.log(f'recorded {len(recorder.truth)} validation ticks')


def results(urdf_file, seed, calibration, recorder, estimator_logs):
    """Return the demo's figures: force errors by phase, offline and over DDS, rates, faults."""
    robot = Robot.from_file(urdf_file, gravity=calibration.gravity)
    offline = {(model, dynamics): WrenchEstimator(robot, calibration, model=model,
                                                  dynamics=dynamics)
               for model, dynamics in OFFLINE}
    rates = {name: rate_statistics(recorder, name, calibration.ee_frame) for name in NODES}
    for name, stats in rates.items():
        if stats['wrong_frames']:
            raise DemoError(f'{name} estimator published frame_id '
                            f'{stats["wrong_frames"]}, expected {calibration.ee_frame}')
    ticks, outputs = common_ticks(recorder, seed)
    if not ticks:
        raise DemoError('no validation tick was heard from every estimator node')
    offline_errors, online_errors = force_errors(recorder, ticks, offline, outputs)
    truth = [recorder.truth[t][:3] for t in ticks]

    def by_phase(errors):
        return {name: phase_errors(recorder.phases, ticks, e, truth)
                for name, e in errors.items()}
    return {'offline': by_phase(offline_errors), 'online': by_phase(online_errors),
            'phases': recorder.phases.evaluated(), 'ticks': len(ticks),
            'heard': len(recorder.truth), 'rates': rates, 'calibration': calibration,
            'recorder': recorder,
            'faults': {name: fault_warnings(path) for name, path in estimator_logs.items()}}


FAULT_WARNING = re.compile(r'\[WARN\].*(disagree|jumped by|stuck at|outside the range|'
                           r'withheld by the fault monitor)')


def fault_warnings(log_path):
    """Count the fault monitor's warnings in a node's log (throttled to one a second)."""
    with open(log_path, encoding='utf-8', errors='replace') as f:
        return sum(1 for line in f if FAULT_WARNING.search(line))


ROW_NAMES = {NOMINAL: 'naive: Ctz x torque about the nominal axis',
             'actual_frame': 'paper: actual sensing frame (eq. 23)',
             'compliance': 'compliance: all 6 coefficients'}


def phase_title(phase):
    return phase if phase == STILL else f'{phase.split()[1]} rad/s'


def node_of(model, dynamics):
    return next((name for name, spec in NODES.items() if spec == (model, dynamics)), None)


def cell(errors, phase, what='rms'):
    value = errors.get(phase, {}).get(what, float('nan'))
    return f'{value:.4f}'


def format_table(result):
    offline, online, cal = result['offline'], result['online'], result['calibration']
    phases = result['phases']
    moving = [p for p in phases if p.startswith(MOVING)]
    head = ''.join(f' {phase_title(p) + " offline":>17} | {"DDS":>7} |' for p in phases)
    rule = ''.join(f' {"-" * 17} | {"-" * 7} |' for _ in phases)
    lines = [f'Force RMS error [N] against sim/true_wrench: pushes of 0-5 N, still and while '
             f'every joint sways (0.3 Hz, peak joint speed in the header), {result["ticks"]} '
             'ticks '
             f'(calibration: {cal.samples} samples; model chosen by the fit: {cal.model})', '',
             f'| {"model":45} | {"dynamics":8} |{head}',
             f'| {"-" * 45} | {"-" * 8} |{rule}']
    for model, dynamics in OFFLINE:
        node = node_of(model, dynamics)
        cells = ''.join(f' {cell(offline[(model, dynamics)], p):>17} | '
                        f'{cell(online[node], p) if node else "-":>7} |' for p in phases)
        lines.append(f'| {ROW_NAMES[model]:45} | {dynamics:8} |{cells}')
    head = ''.join(f' {phase_title(p) + " offline":>17} | {"DDS":>7} |' for p in moving)
    rule = ''.join(f' {"-" * 17} | {"-" * 7} |' for _ in moving)
    lines += ['', 'Phantom force [N] while moving with no contact at all (RMS of the estimate, '
              'compliance model):', '', f'| {"dynamics":8} |{head}', f'| {"-" * 8} |{rule}']
    for dynamics in ('static', 'full'):
        node = node_of('compliance', dynamics)
        cells = ''.join(f' {cell(offline[("compliance", dynamics)], p, "phantom"):>17} | '
                        f'{cell(online[node], p, "phantom") if node else "-":>7} |'
                        for p in moving)
        lines.append(f'| {dynamics:8} |{cells}')
    lines += ['', f'offline = the core estimator in this process on the recorded joint states '
              "and gauges (velocities as recorded, accelerations by the nodes' filter); the "
              f'same ticks for every column (of {result["heard"]} heard).']
    for name in NODES:
        s = result['rates'][name]
        lines.append(f'estimator_{name}: {s["rate"]:.1f} ee_wrench/s for {s["gauge_rate"]:.1f} '
                     f'gauge msgs/s; latency gauge stamp -> ee_wrench here p50 '
                     f'{s["latency_p50"]:.2f} ms, p99 {s["latency_p99"]:.2f} ms')
    for name, count in result.get('faults', {}).items():
        note = ('excluding; a healthy arm should give none' if NODES[name][1] == 'full' else
                'reporting only; static dynamics: the motion reads as faults')
        lines.append(f'estimator_{name}: {count} fault warnings in its log (fault monitor '
                     f'{note})')
    return '\n'.join(lines)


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


if __name__ == '__main__':
    sys.exit(main())
