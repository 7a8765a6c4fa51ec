"""
Fault drill over DDS: the estimator node fed a moving simulated arm at 500 Hz, gauges faulted.

    python -m torque_calib_ros.harness.fault_drill [--clean 60] [--sensors 0,1,...] [--out DIR]

The calibration is fitted here from simulated static samples of the same true sensors
(the paper's Table 1 on the bundled arm, tilted mount). This process publishes joint
states (positions and velocities, as a driver does) and stamped gauges (sensor_msgs/
JointState) as the sim does: the gauges carry the links' full dynamics along the moves,
and the estimator runs as a user's does (dynamics full, its fault monitor excluding). One
gauge fault at a time (stuck, a 60-sigma bias jump, saturated at the top of its
calibration range, an absurd 1e300); it reads back ee_wrench and the fault monitor's
/diagnostics status. For each fault: the delay from its start to the first status naming
the sensor, and the force error while the sensor is excluded against the same ticks
estimated by the core without the fault (with the accelerations the node's filter makes of
the same joint states). The clean phase counts false alarms.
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
from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.model.joint_motion import JointMotion
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes.plumbing.package_files import bundled_file
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, stamp_seconds, time_message
from torque_calib_ros.sim import routine, truth
from torque_calib_ros.sim.faults import GaugeFault
from torque_calib_ros.tools.orchestrate import NodeProcess, Session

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
        self.robot = Robot.from_file(bundled_file('urdf', 'arm6.urdf'),
                                     gravity=routine.mount_gravity(20.0))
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
        self.ticks = {}   # stamp ns -> (q, healthy z, true wrench, (v, a) as the node's)

    def tick(self, t):
        """-> (routine state, healthy z, faulty z, true wrench) at routine time t."""
        state = self.player.state(t)
        z, external = self.arm.measure(state.positions, wrench_ee=state.wrench,
                                       rng=self.noise, velocities=state.velocities,
                                       accelerations=state.accelerations)
        faulty = z if self.fault is None else self.fault.apply(t, z)
        return state, z, faulty, external

    def estimate_clean(self, q, z, motion):
        """Estimate a tick without its fault by the core, v and a as the node had them."""
        return self.offline.estimate(q, z, velocities=motion[0],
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
        self.t0 = clock_seconds(self.clock)
        node.create_timer(1.0 / RATE, self._tick)

    def now(self):
        return clock_seconds(self.clock) - self.t0

    def _tick(self):
        t = self.now()
        state, z, faulty, external = self.drill.tick(t)
        stamp = time_message(self.t0 + t)
        key = stamp.sec * NANOSECONDS + stamp.nanosec
        # The node's own conversion of the stamp: its filter sees the same dt.
        motion = self.drill.motion.update(stamp_seconds(stamp), state.positions,
                                          state.velocities)
        self.drill.ticks[key] = (state.positions, z, external, motion)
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


def force_rms(errors):
    return float(np.sqrt(np.mean(np.sum(np.square(errors), axis=1)))) if errors else float('nan')


def run_fault(feed, drill, kind, sensor):
    """Inject one fault for FAULT_TIME, heal for HEAL_TIME; -> its figures."""
    name = drill.calibration.sensor_names[sensor]
    size = {'bias': BIAS_SIGMA * drill.arm.noise[sensor],
            'saturate': drill.calibration.sensors[sensor].reading_range[1]}.get(kind, 0.0)
    start = feed.now()
    first_status = len(feed.statuses)
    drill.fault = GaugeFault(kind, sensor, start, size)
    feed.session.spin_for(FAULT_TIME)
    drill.fault = None
    feed.session.spin_for(HEAL_TIME)
    named = [t for t, values, _ in feed.statuses[first_status:]
             if name in values['suspect_sensors'].split(',')]
    wrong = sorted({s for _, values, _ in feed.statuses[first_status:]
                    for s in values['suspect_sensors'].split(',')} - {name, 'none'})
    excluded = [(t, values) for t, values, _ in feed.statuses[first_status:]
                if name in values['excluded_sensors'].split(',')]
    delay = named[0] - start if named else None
    errors, clean = [], []
    if named:
        begin, end = named[0], start + FAULT_TIME
        for key, (force, _) in feed.out.items():
            t = key / NANOSECONDS - feed.t0
            if begin <= t < end and key in drill.ticks:
                q, z, external, motion = drill.ticks[key]
                errors.append(force - external[:3])
                clean.append(drill.estimate_clean(q, z, motion)[:3] - external[:3])
    last = feed.statuses[-1][1]['suspect_sensors'] if feed.statuses else 'none'
    return {'kind': kind, 'sensor': name, 'named_after_s': delay, 'wrong': wrong,
            'excluded': bool(excluded), 'error_excluded': force_rms(errors),
            'error_clean': force_rms(clean), 'ticks': len(errors), 'healed': last == 'none'}


def run_clean(feed, seconds):
    """Clean data for `seconds`: -> (false alarms, withheld outputs, force RMS)."""
    first, start = len(feed.statuses), feed.now()
    published_before = len(feed.out)
    feed.session.spin_for(seconds)
    alarms = [values['suspect_sensors'] for _, values, level in feed.statuses[first:]
              if level != DiagnosticStatus.OK]
    errors = [force - feed.drill.ticks[key][2][:3] for key, (force, arrival) in feed.out.items()
              if arrival >= start and key in feed.drill.ticks]
    sent = int(seconds * RATE)
    return {'seconds': seconds, 'false_alarms': len(alarms), 'alarms': alarms[:5],
            'published': len(feed.out) - published_before, 'sent_about': sent,
            'force_rms': force_rms(errors)}


def drill(folder, clean_seconds, kinds, sensors, log=print):
    """Run the whole drill; -> (clean figures, list of fault figures)."""
    d = Drill(folder)
    with Session('fault_drill') as session, NodeProcess(
            'nodes.estimator', os.path.join(folder, 'estimator.log'), {
                'calibration_file': d.calibration_file, 'urdf_file': d.urdf,
                'gauge_type': 'joint_state'}) as node:
        node.wait_for_log('wrench ON the tool', STARTUP)
        feed = Feed(session, d)
        session.spin_until(lambda: len(feed.out) > RATE, STARTUP, 'the first ee_wrench')
        clean = run_clean(feed, clean_seconds)
        log(f'clean {clean_seconds:g} s: {clean}')
        faults = []
        for kind in kinds:
            for sensor in sensors:
                faults.append(run_fault(feed, d, kind, sensor))
                log(faults[-1])
    return clean, faults


def table(clean, faults):
    lines = [f'clean {clean["seconds"]:g} s at {RATE:g} Hz: {clean["false_alarms"]} false '
             f'alarms, {clean["published"]} wrenches (about {clean["sent_about"]} gauge '
             f'samples sent), force RMS {clean["force_rms"]:.4f} N', '',
             '| fault | sensor | named after [s] | others named | force RMS excluded [N] | '
             'same ticks without the fault [N] | ratio | re-admitted |',
             '| --- | --- | --- | --- | --- | --- | --- | --- |']
    for f in faults:
        delay = 'never' if f['named_after_s'] is None else f'{f["named_after_s"]:.3f}'
        ratio = f['error_excluded'] / f['error_clean'] if f['ticks'] else float('nan')
        lines.append(f'| {f["kind"]} | {f["sensor"]} | {delay} | {",".join(f["wrong"]) or "-"}'
                     f' | {f["error_excluded"]:.4f} | {f["error_clean"]:.4f} | {ratio:.2f} | '
                     f'{"yes" if f["healed"] else "no"} |')
    return '\n'.join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--clean', type=float, default=60.0, help='seconds of clean data')
    parser.add_argument('--sensors', default='0,1,2,3,4,5,6,7',
                        help='sensor indices to fault, comma-separated')
    parser.add_argument('--kinds', default=','.join(KINDS))
    parser.add_argument('--out', help='keep the files in this folder')
    args = parser.parse_args(argv)
    folder = args.out or tempfile.mkdtemp(prefix='fault_drill.')
    os.makedirs(folder, exist_ok=True)
    sensors = [int(s) for s in args.sensors.split(',')]
    clean, faults = drill(folder, args.clean, args.kinds.split(','), sensors,
                          log=lambda s: sys.stderr.write(f'{s}\n'))
    print(table(clean, faults))
    return 0


if __name__ == '__main__':
    sys.exit(main())
