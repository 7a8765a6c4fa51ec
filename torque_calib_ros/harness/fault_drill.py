"""
Fault drill over DDS: the estimator node fed a moving simulated arm at 500 Hz, gauges faulted.

    python -m torque_calib_ros.harness.fault_drill [--clean 60] [--sensors 0,1,...]
        [--sequences 7-0,1-6] [--out DIR]

The calibration is fitted here from simulated static samples of the same true sensors
(the paper's Table 1 on the bundled arm, tilted mount). This process publishes joint
states (positions and velocities, as a driver does) and stamped gauges (sensor_msgs/
JointState) as the sim does: the gauges carry the links' full dynamics along the moves,
and the estimator runs as a user's does (dynamics full, its fault monitor excluding). One
gauge fault at a time (stuck, a 60-sigma bias jump, saturated at the top of its
calibration range, an absurd 1e300); it reads back ee_wrench and the fault monitor's
/diagnostics status. For each fault: the delay from its start to the first status naming
the sensor, and the force RMS (per axis) while the sensor is excluded against the same ticks
estimated by the core without the fault (with the accelerations the node's filter makes of
the same joint states). The clean phase counts false alarms.

Every time here is the routine's own (ticks / RATE), not the wall clock: the arm holds its
start pose until the estimator has published a second of wrenches, then the routine starts
at 0 and each fault has its fixed interval in it. So the faults land on the same moves and
pushes in every run, however long DDS took to discover the estimator (a drill timed from its
launch put them on other phases, and failed about one run in five).
"""
import argparse
import os
import sys
import tempfile

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.model.joint_motion import JointMotion
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes.plumbing.package_files import bundled_file
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, stamp_seconds, time_message
from torque_calib_ros.sim import routine, truth
from torque_calib_ros.sim.faults import FaultSequence, GaugeFault
from torque_calib_ros.tools.demo.processes import NodeProcess, Session

RATE = 500.0            # Hz, as the sim
NOISE_TORQUE = 0.005    # N m: with 400 samples every sensor of the bundled arm is identifiable
POSES = 134             # x 3 loads ~ 400 calibration samples
FAULT_TIME = 2.0        # s each fault lasts
HEAL_TIME = 2.5         # s after it, for the sensor to be re-admitted (hold time 1 s)
STARTUP = 60.0          # s for the estimator process
KINDS = ('stuck', 'bias', 'saturate', 'absurd')
BIAS_SIGMA = 60.0
NANOSECONDS = 10**9


def fault_status(array):
    for status in array.status:
        if status.name.endswith('sensor faults'):
            return {kv.key: kv.value for kv in status.values}, status.level
    return None


class Drill:
    """The true arm, its fitted calibration, and the feed."""

    def __init__(self, folder, seed=0):
        self.seed = seed
        self.robot = Robot.from_file(bundled_file('urdf', 'arm6.urdf'),
                                     gravity=routine.mount_gravity(routine.MOUNT_TILT))
        self.layout = load_layout(bundled_file('config', 'sensors.yaml'))
        rng = np.random.default_rng(seed)
        self.arm = truth.TruthArm(self.robot, self.layout,
                                  truth.table1_sensors(NOISE_TORQUE, rng))
        loads = [(0.0, (0.0, 0.0, 0.0))] + [(0.5, c) for c in truth.CALIBRATION_BAR]
        samples = truth.calibration_samples(
            self.arm, truth.random_positions(self.robot, POSES, rng), loads, rng)
        self.calibration = fit_calibration(self.robot, self.layout, samples)
        self.calibration_file = os.path.join(folder, 'calibration.yaml')
        write_calibration(self.calibration_file, self.calibration)
        self.urdf = str(bundled_file('urdf', 'arm6.urdf'))
        self.player = routine.RoutinePlayer(
            routine.validation_steps(self.robot, rng, 400, 5.0, 1.0, 1.0),
            np.zeros(len(self.robot.joint_names)), 0.0)
        self.noise = np.random.default_rng([seed, 1])
        self.offline = WrenchEstimator(self.robot, self.calibration, dynamics='full')
        # The node's filter on the same joint states gives it the same accelerations.
        self.motion = JointMotion()
        self.fault = None
        # stamp ns -> (q, healthy z, true wrench, (v, a) as the node's, routine time)
        self.ticks = {}

    def tick(self, t, noise=None):
        """-> (routine state, healthy z, faulty z, true wrench) at routine time t."""
        state = self.player.state(t)
        z, external = self.arm.measure(state.positions, wrench_ee=state.wrench,
                                       rng=self.noise if noise is None else noise,
                                       velocities=state.velocities,
                                       accelerations=state.accelerations)
        faulty = z if self.fault is None else self.fault.apply(t, z)
        return state, z, faulty, external

    def estimate_clean(self, q, z, motion, active=None):
        """Estimate a tick without its fault by the core, v and a as the node had them."""
        return self.offline.estimate(q, z, active=active, velocities=motion[0],
                                     accelerations=motion[1]).wrench


class Feed:
    """Publishes the drill at RATE from a timer; collects outputs and fault statuses."""

    def __init__(self, session, drill):
        node = session.node
        self.session, self.drill = session, drill
        self.js = node.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
        self.gauges = node.create_publisher(JointState, 'gauges', qos_profile_sensor_data)
        self.out = {}
        self.statuses = []
        node.create_subscription(WrenchStamped, 'ee_wrench', self._on_wrench,
                                 qos_profile_sensor_data)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 100)
        self.clock = node.get_clock()
        # Stamps advance by exactly one period a tick, as the routine does: the node's
        # filters see the dt the gauges' motion had. Never ahead of the clock (a timer does
        # not fire early), behind it by the ticks a loaded machine skipped.
        self.t0 = clock_seconds(self.clock)
        self.sent = 0
        self.ticks = None   # ticks of the routine so far; None: holding the start pose
        # The start pose's noise has its own stream: the routine's draws are the same
        # however many ticks the wait took.
        self.waiting_noise = np.random.default_rng([drill.seed, 2])
        node.create_timer(1.0 / RATE, self._tick)

    def start(self):
        """Start the routine (and its clock) at the next tick."""
        self.ticks = 0

    def now(self):
        """Return the routine time of the last tick sent: the drill's clock."""
        return 0.0 if not self.ticks else (self.ticks - 1) / RATE

    def spin_to(self, t):
        """Spin until the routine has reached time t."""
        self.session.spin_until(lambda: self.now() >= t, STARTUP + 3.0 * (t - self.now()),
                                f'routine time {t:g} s')

    def _tick(self):
        if self.ticks is None:
            t, noise = 0.0, self.waiting_noise
        else:
            t, noise = self.ticks / RATE, None
            self.ticks += 1
        state, z, faulty, external = self.drill.tick(t, noise)
        self.sent += 1
        stamp = time_message(self.t0 + self.sent / RATE)
        key = stamp.sec * NANOSECONDS + stamp.nanosec
        # The node's own conversion of the stamp: its filter sees the same dt.
        motion = self.drill.motion.update(stamp_seconds(stamp), state.positions,
                                          state.velocities)
        self.drill.ticks[key] = (state.positions, z, external, motion, t)
        js = JointState(name=self.drill.robot.joint_names, position=state.positions.tolist(),
                        velocity=state.velocities.tolist())
        js.header.stamp = stamp
        self.js.publish(js)
        gauges = JointState(name=self.drill.layout.names, effort=faulty.tolist())
        gauges.header.stamp = stamp
        self.gauges.publish(gauges)

    def _on_wrench(self, msg):
        f = msg.wrench.force
        self.out[msg.header.stamp.sec * NANOSECONDS + msg.header.stamp.nanosec] = (
            np.array([f.x, f.y, f.z]), self.now())

    def _on_diagnostics(self, msg):
        found = fault_status(msg)
        if found is not None:
            self.statuses.append((self.now(), found[0], found[1]))


def run_fault(feed, drill, kind, sensor, start):
    """Inject one fault at routine time `start` for FAULT_TIME, heal for HEAL_TIME."""
    name = drill.calibration.sensor_names[sensor]
    size = {'bias': BIAS_SIGMA * drill.arm.noise[sensor],
            'saturate': drill.calibration.sensors[sensor].reading_range[1]}.get(kind, 0.0)
    feed.spin_to(start - 1.0 / RATE)
    first_status = len(feed.statuses)
    drill.fault = GaugeFault(kind, sensor, start, size, end=start + FAULT_TIME)
    feed.spin_to(start + FAULT_TIME + HEAL_TIME)
    drill.fault = None
    named = [t for t, values, _ in feed.statuses[first_status:]
             if name in values['suspect_sensors'].split(',')]
    wrong = sorted({s for _, values, _ in feed.statuses[first_status:]
                    for s in values['suspect_sensors'].split(',')} - {name, 'none'})
    excluded = [(t, values) for t, values, _ in feed.statuses[first_status:]
                if name in values['excluded_sensors'].split(',')]
    delay = named[0] - start if named else None
    errors, clean, without = [], [], []
    others = np.ones(len(drill.calibration.sensors), dtype=bool)
    others[sensor] = False
    if named:
        begin, end = named[0], start + FAULT_TIME
        for key, (force, _) in feed.out.items():
            if key in drill.ticks and begin <= drill.ticks[key][4] < end:
                q, z, external, motion, _ = drill.ticks[key]
                errors.append(force - external[:3])
                clean.append(drill.estimate_clean(q, z, motion)[:3] - external[:3])
                without.append(drill.estimate_clean(q, z, motion, others)[:3] - external[:3])
    last = feed.statuses[-1][1]['suspect_sensors'] if feed.statuses else 'none'
    return {'kind': kind, 'sensor': name, 'named_after_s': delay, 'wrong': wrong,
            'excluded': bool(excluded), 'error_excluded': force_rms(errors),
            'error_clean': force_rms(clean), 'error_without': force_rms(without),
            'ticks': len(errors), 'healed': last == 'none'}


def in_statuses(feed, first, key, name, after):
    """Routine times from `after` on of the statuses (from index `first`) listing `name`."""
    return [t for t, values, _ in feed.statuses[first:]
            if t >= after and name in values[key].split(',')]


def run_sequence(feed, drill, stuck, biased, start):
    """
    Gauge `stuck` stuck from `start` for FAULT_TIME; as it moves again `biased` jumps.

    -> its figures: the delay to naming the second, when the first is back, the share of
    the second fault's ticks published, and the force error from the first's return to the
    fault's end against the core's solve of the same ticks without the biased sensor.
    """
    names = drill.calibration.sensor_names
    recover, end = start + FAULT_TIME, start + 2 * FAULT_TIME
    feed.spin_to(start - 1.0 / RATE)
    first = len(feed.statuses)
    drill.fault = FaultSequence((
        GaugeFault('stuck', stuck, start, end=recover),
        GaugeFault('bias', biased, recover, BIAS_SIGMA * drill.arm.noise[biased], end=end)))
    feed.spin_to(end + HEAL_TIME)
    drill.fault = None
    named = in_statuses(feed, first, 'suspect_sensors', names[biased], recover)
    out = in_statuses(feed, first, 'excluded_sensors', names[stuck], start)
    back = [t for t, values, _ in feed.statuses[first:] if out and t > out[0]
            and names[stuck] not in values['excluded_sensors'].split(',')]
    others = np.ones(len(names), dtype=bool)
    others[biased] = False
    sent = [key for key, tick in drill.ticks.items() if recover <= tick[4] < end]
    errors, without = [], []
    for key in sent:
        q, z, external, motion, t = drill.ticks[key]
        if key in feed.out and back and t >= back[0]:
            errors.append(feed.out[key][0] - external[:3])
            without.append(drill.estimate_clean(q, z, motion, others)[:3] - external[:3])
    return {'stuck': names[stuck], 'biased': names[biased],
            'named_after_s': named[0] - recover if named else None,
            'back_after_s': back[0] - recover if back else None,
            'published': sum(key in feed.out for key in sent) / max(len(sent), 1),
            'error': force_rms(errors), 'error_without': force_rms(without),
            'ticks': len(errors)}


def run_clean(feed, seconds):
    """Clean data for `seconds` from the routine's start: -> (false alarms, outputs, RMS)."""
    feed.start()
    first, start = len(feed.statuses), 0.0
    published_before = len(feed.out)
    feed.spin_to(seconds)
    alarms = [values['suspect_sensors'] for _, values, level in feed.statuses[first:]
              if level != DiagnosticStatus.OK]
    errors = [force - feed.drill.ticks[key][2][:3] for key, (force, arrival) in feed.out.items()
              if arrival >= start and key in feed.drill.ticks]
    sent = int(seconds * RATE)
    return {'seconds': seconds, 'false_alarms': len(alarms), 'alarms': alarms[:5],
            'published': len(feed.out) - published_before, 'sent_about': sent,
            'force_rms': force_rms(errors)}


def drill(folder, clean_seconds, kinds, sensors, log=print, sequences=()):
    """
    Run the whole drill; -> (clean figures, fault figures, sequence figures).

    sequences: (stuck, biased) sensor pairs for run_sequence, after the single faults.
    """
    d = Drill(folder)
    with Session('fault_drill') as session, NodeProcess(
            'nodes.estimator', os.path.join(folder, 'estimator.log'), {
                'calibration_file': d.calibration_file, 'urdf_file': d.urdf,
                'gauge_type': 'joint_state'}) as node:
        node.wait_for_log('wrench ON the tool', STARTUP)
        feed = Feed(session, d)
        # The start pose held until a second of wrenches came back: then the routine runs.
        session.spin_until(lambda: len(feed.out) > RATE, STARTUP, 'the first ee_wrench')
        clean = run_clean(feed, clean_seconds)
        log(f'clean {clean_seconds:g} s: {clean}')
        faults = []
        for k, (kind, sensor) in enumerate((k, s) for k in kinds for s in sensors):
            faults.append(run_fault(feed, d, kind, sensor,
                                    clean_seconds + k * (FAULT_TIME + HEAL_TIME)))
            log(faults[-1])
        start = clean_seconds + len(faults) * (FAULT_TIME + HEAL_TIME)
        runs = []
        for k, (stuck, biased) in enumerate(sequences):
            runs.append(run_sequence(feed, d, stuck, biased,
                                     start + k * (2 * FAULT_TIME + HEAL_TIME)))
            log(runs[-1])
    return clean, faults, runs


def table(clean, faults):
    lines = [f'clean {clean["seconds"]:g} s at {RATE:g} Hz: {clean["false_alarms"]} false '
             f'alarms, {clean["published"]} wrenches (about {clean["sent_about"]} gauge '
             f'samples sent), force RMS (per axis) {clean["force_rms"]:.4f} N', '',
             '| fault | sensor | named after [s] | others named | '
             'force RMS (per axis) excluded [N] | same ticks without the fault [N] | ratio | '
             'the others alone [N] | re-admitted |',
             '| --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for f in faults:
        delay = 'never' if f['named_after_s'] is None else f'{f["named_after_s"]:.3f}'
        ratio = f['error_excluded'] / f['error_clean'] if f['ticks'] else float('nan')
        lines.append(f'| {f["kind"]} | {f["sensor"]} | {delay} | {",".join(f["wrong"]) or "-"}'
                     f' | {f["error_excluded"]:.4f} | {f["error_clean"]:.4f} | {ratio:.2f} | '
                     f'{f["error_without"]:.4f} | {"yes" if f["healed"] else "no"} |')
    return '\n'.join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--clean', type=float, default=60.0, help='seconds of clean data')
    parser.add_argument('--sensors', default='0,1,2,3,4,5,6,7',
                        help='sensor indices to fault, comma-separated')
    parser.add_argument('--kinds', default=','.join(KINDS))
    parser.add_argument('--sequences', default='',
                        help='stuck-biased sensor index pairs, comma-separated (1-6,6-3)')
    parser.add_argument('--out', help='keep the files in this folder')
    args = parser.parse_args(argv)
    folder = args.out or tempfile.mkdtemp(prefix='fault_drill.')
    os.makedirs(folder, exist_ok=True)
    sensors = [int(s) for s in args.sensors.split(',')]
    sequences = [tuple(int(k) for k in pair.split('-')) for pair in args.sequences.split(',')
                 if pair]
    clean, faults, _ = drill(folder, args.clean, args.kinds.split(','), sensors,
                             log=lambda s: sys.stderr.write(f'{s}\n'), sequences=sequences)
    print(table(clean, faults))
    return 0


if __name__ == '__main__':
    sys.exit(main())
