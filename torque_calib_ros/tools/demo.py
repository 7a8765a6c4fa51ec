"""
demo: sim -> calibrate -> estimator over DDS on this machine, ending with an accuracy table.

1. `plan` chooses the calibration poses (poses.yaml); the sim (arm mounted tilted 20 deg,
   gauges with Table 1 crosstalk) plays that operator's calibration session; the calibrate
   node auto-captures still periods; the sim sets its
   load_mass/load_com over the parameter service when it hangs the weight.
2. ~/compute fits and writes the calibration YAML.
3. Two estimator nodes (the paper's actual_frame model, the compliance model) run while
   the sim pushes the tool with known 0-5 N forces; their ee_wrench is compared with
   sim/true_wrench. The naive estimate (each gauge read as Ctz times the torque about its
   nominal axis, J in the nominal joint frames: what the paper improves on) and both models
   are also computed in this process on the same recorded data.

The gauges go out as stamped sensor_msgs/JointState (gauge_type joint_state), so every
ee_wrench is matched to the true wrench of its own gauge sample. Everything runs in a
private ROS domain with discovery on this host only.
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

from torque_calib_ros.core.calibration_file import read_calibration
from torque_calib_ros.core.estimation import MODELS, NOMINAL, WrenchEstimator
from torque_calib_ros.core.layout import load_layout
from torque_calib_ros.core.pose_planning import plan_poses
from torque_calib_ros.core.poses_file import write_poses
from torque_calib_ros.core.report import report_path
from torque_calib_ros.core.robot import Robot
from torque_calib_ros.nodes.messages import GaugeReader, JointStateReader
from torque_calib_ros.nodes.package_files import bundled_file
from torque_calib_ros.nodes.robot_description import ROBOT_DESCRIPTION_QOS
from torque_calib_ros.nodes.sim import ROUTINE_TOPIC, TRUE_WRENCH_TOPIC
from torque_calib_ros.sim.routine import mount_gravity
from torque_calib_ros.sim.truth import CALIBRATION_BAR
from torque_calib_ros.tools.orchestrate import (claim_domain, NodeProcess, private_domain,
                                                Session, Timeout)

MOUNT_TILT = 20.0          # deg about base x: lets gravity excite the base-yaw sensor
POSES_PER_LOAD = 30
LOAD_KG = 0.5
VALIDATION_POSES = 12
TIME_LIMIT = 240.0         # s, the whole demo
STARTUP_TIMEOUT = 30.0     # s for a node process to come up
SERVICE_TIMEOUT = 60.0     # s for ~/compute (a fit takes about a second)
# Fast operator: short moves and dwells; the calibrate node's still_time and
# average_window fit inside the dwell.
MOVE_TIME = 0.4
DWELL_TIME = 0.5
STILL_TIME = 0.25
AVERAGE_WINDOW = 0.2
RAMP_TIME = 2.0
# Offline estimates (three models in this process) use at most this many validation ticks.
OFFLINE_TICKS = 2000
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
        self.positions, self.gauges, self.truth = {}, {}, {}
        self.outputs = {model: [] for model in ee_topics}
        self.heard = dict.fromkeys(ee_topics, 0)   # outputs before recording too
        node.create_subscription(String, ROUTINE_TOPIC, self._routine,
                                 ROBOT_DESCRIPTION_QOS)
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
            self.positions[self._key(msg.header.stamp)] = self.joints.read(msg)[0]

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


def force_rms(errors):
    return float(np.sqrt(np.mean(np.sum(np.square(errors), axis=1)))) if len(errors) else \
        float('nan')


def common_ticks(recorder, seed):
    """
    Pick the validation ticks heard completely (inputs, truth, every node's output).

    At most OFFLINE_TICKS of them, drawn at random; both columns of the table use them.
    """
    ticks = set(recorder.positions) & set(recorder.gauges) & set(recorder.truth)
    outputs = {model: {t: w for t, w, _, _ in out} for model, out in recorder.outputs.items()}
    for by_stamp in outputs.values():
        ticks &= set(by_stamp)
    ticks = sorted(ticks)
    if len(ticks) > OFFLINE_TICKS:
        ticks = sorted(np.random.default_rng(seed).choice(ticks, OFFLINE_TICKS, replace=False))
    return ticks, outputs


def force_errors(recorder, ticks, estimators, outputs):
    """Force errors against the truth: offline per estimator, and of each node's output."""
    offline = {name: [] for name in estimators}
    online = {model: [] for model in outputs}
    for t in ticks:
        truth = np.asarray(recorder.truth[t][:3])
        for name, estimator in estimators.items():
            wrench = estimator.estimate(recorder.positions[t], recorder.gauges[t]).wrench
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

    def __init__(self, out_dir, poses_per_load, validation_poses, seed, time_limit, say):
        self.out = out_dir
        self.poses_per_load, self.validation_poses, self.seed = (poses_per_load,
                                                                 validation_poses, seed)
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
            topics = {model: f'ee_wrench_{model}' for model in MODELS}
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
                'ramp_time': RAMP_TIME, 'load_mass': LOAD_KG, 'poses_file': self.poses_file})
            self.calibrate_phase(session, recorder, calibrate)
            calibration = self.compute(session, calibrate)
            estimators = {model: self.launch('nodes.estimator', f'estimator_{model}', {
                'calibration_file': self.calibration_file, 'model': model,
                'gauge_type': 'joint_state'}, ros_args=('-r', f'ee_wrench:={topic}'))
                for model, topic in topics.items()}
            for process in estimators.values():
                process.wait_for_log('wrench ON the tool', self.remaining(STARTUP_TIMEOUT))
            # Discovery takes a moment: validate once every estimator's output gets here.
            session.spin_until(lambda: all(recorder.heard.values()),
                               self.remaining(STARTUP_TIMEOUT), 'ee_wrench from every estimator')
            self.validate(session, recorder, sim)
            self.stop_all()
        return self.results(calibration, recorder)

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
        self.log(f'validation routine: {self.validation_poses} pushes ramped 0 -> 5 N -> 0 '
                 'on the tool; two estimator nodes publish ee_wrench')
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

    def results(self, calibration, recorder):
        robot = Robot.from_file(self.urdf_file, gravity=calibration.gravity)
        offline = {model: WrenchEstimator(robot, calibration, model=model)
                   for model in (NOMINAL,) + MODELS}
        rates = {model: rate_statistics(recorder, model, calibration.ee_frame)
                 for model in MODELS}
        for model, stats in rates.items():
            if stats['wrong_frames']:
                raise DemoError(f'{model} estimator published frame_id '
                                f'{stats["wrong_frames"]}, expected {calibration.ee_frame}')
        ticks, outputs = common_ticks(recorder, self.seed)
        if not ticks:
            raise DemoError('no validation tick was heard from every estimator node')
        offline_errors, online_errors = force_errors(recorder, ticks, offline, outputs)
        return {'offline': {name: force_rms(e) for name, e in offline_errors.items()},
                'online': {name: force_rms(e) for name, e in online_errors.items()},
                'ticks': len(ticks), 'heard': len(recorder.truth), 'rates': rates,
                'calibration': calibration, 'recorder': recorder}


ROW_NAMES = {NOMINAL: 'naive: Ctz x torque about the nominal axis',
             'actual_frame': 'paper: actual sensing frame (eq. 23)',
             'compliance': 'compliance: all 6 coefficients'}


def format_table(result):
    offline, online, cal = result['offline'], result['online'], result['calibration']
    lines = [f'Force RMS error against sim/true_wrench: pushes of 0-5 N at random poses, '
             f'{result["ticks"]} ticks (calibration: {cal.samples} samples; model chosen by '
             f'the fit: {cal.model})', '',
             f'| {"model":45} | offline [N] | estimator node over DDS [N] |',
             f'| {"-" * 45} | ----------- | --------------------------- |']
    for name in (NOMINAL,) + MODELS:
        node = f'{online[name]:.4f}' if name in online else '-'
        lines.append(f'| {ROW_NAMES[name]:45} | {offline[name]:11.4f} | {node:>27} |')
    lines += ['', f'offline = the core estimator in this process on the recorded joint states '
              f'and gauges; the same ticks for both columns (of {result["heard"]} heard).']
    for model in MODELS:
        s = result['rates'][model]
        lines.append(f'estimator_{model}: {s["rate"]:.1f} ee_wrench/s for {s["gauge_rate"]:.1f} '
                     f'gauge msgs/s; latency gauge stamp -> ee_wrench here p50 '
                     f'{s["latency_p50"]:.2f} ms, p99 {s["latency_p99"]:.2f} ms')
    return '\n'.join(lines)


def parse_args(argv):
    doc = __doc__.strip().splitlines()
    parser = argparse.ArgumentParser(prog='demo', description=doc[0],
                                     epilog='\n'.join(doc[2:]),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', help='directory for the calibration, journal and logs '
                        '(default: a new temporary directory, kept)')
    parser.add_argument('--poses-per-load', type=int, default=POSES_PER_LOAD,
                        help='calibration poses per load: the plan has three times as many '
                        '(default %(default)s)')
    parser.add_argument('--validation-poses', type=int, default=VALIDATION_POSES,
                        help='validation pushes (default %(default)s)')
    parser.add_argument('--seed', type=int, default=0, help='sim random seed')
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
                lambda text: print(text, flush=True))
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
