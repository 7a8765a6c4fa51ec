"""The calibrate node over DDS: auto capture, services, run-time load, resume after a crash."""
import os
import re
import signal

from conftest import ARM_URDF, SENSORS
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from torque_calib_ros.core.files.samples import read_samples
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, time_message
from torque_calib_ros.sim.routine import mount_gravity
from torque_calib_ros.sim.truth import random_positions, table1_sensors, TruthArm
from torque_calib_ros.tools.demo.processes import NodeProcess, Session

pytestmark = pytest.mark.ros

STARTUP = 30.0
WAIT = 10.0
RATE = 200.0          # Hz of the test's joint states and gauges
STILL_TIME = 0.3
AVERAGE_WINDOW = 0.2
HOLD = 0.5            # s still at each pose: more than STILL_TIME + the poll period
MOVE = 0.15           # s moving between poses
GRAVITY = list(mount_gravity(20.0))
MAX_POSES = 10        # poses tried while a restarted node is being discovered
SAMPLE_LINE = r'sample (\d+) \(load ([\d.]+) kg\): identifiable (\d+)/8'


class Operator:
    """Moves a true arm between poses at RATE, publishing what its sensors read."""

    def __init__(self, session):
        self.session = session
        self.robot = Robot.from_file(ARM_URDF, gravity=GRAVITY)
        self.layout = load_layout(SENSORS)
        self.arm = TruthArm(self.robot, self.layout, table1_sensors(0.01,
                                                                    np.random.default_rng(5)))
        self.rng = np.random.default_rng(6)
        self.noise = np.random.default_rng(7)
        node = session.node
        self.js = node.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
        self.gauge_pub = node.create_publisher(Float64MultiArray, 'gauges',
                                               qos_profile_sensor_data)
        self.q = np.zeros(len(self.robot.joint_names))
        self.load = (0.0, (0.0, 0.0, 0.0))
        self.set_parameters = node.create_client(SetParameters, '/calibrate/set_parameters')
        self.services = {name: node.create_client(Trigger, f'/calibrate/{name}')
                         for name in ('capture', 'compute', 'reset')}

    def connected(self):
        self.session.spin_until(lambda: self.js.get_subscription_count() > 0
                                and self.gauge_pub.get_subscription_count() > 0,
                                WAIT, 'the calibrate node subscribing')

    def stream(self, seconds, velocity=None, target=None, gauges=None):
        """Publish for `seconds`: still, or moving linearly to `target`."""
        start, steps = self.q.copy(), max(1, int(seconds * RATE))
        for k in range(steps):
            if target is not None:
                self.q = start + (target - start) * (k + 1) / steps
            speed = (target - start) / seconds if target is not None else np.zeros_like(start)
            msg = JointState(name=self.robot.joint_names, position=self.q.tolist(),
                             velocity=speed.tolist())
            msg.header.stamp = time_message(clock_seconds(
                self.session.node.get_clock()))
            self.js.publish(msg)
            z = gauges if gauges is not None else self.arm.readings(
                self.q, load_kg=self.load[0], load_com=self.load[1], rng=self.noise).tolist()
            self.gauge_pub.publish(Float64MultiArray(data=z))
            self.session.spin_for(1.0 / RATE)

    def poses(self, count, gauges=None):
        for q in random_positions(self.robot, count, self.rng):
            self.stream(MOVE, target=q)
            self.stream(HOLD, gauges=gauges)

    def hang(self, mass, com):
        """Hang the weight, then tell the node (as an operator would)."""
        self.load = (mass, com)
        answer = self.session.call(self.set_parameters, SetParameters.Request(parameters=[
            Parameter('load_mass', value=mass).to_parameter_msg(),
            Parameter('load_com', value=list(com)).to_parameter_msg()]), WAIT)
        return answer.results

    def call(self, name):
        return self.session.call(self.services[name], Trigger.Request(), WAIT)


def start(folder, log='calibrate.log', **parameters):
    values = {'sensors_file': str(SENSORS), 'urdf_file': str(ARM_URDF),
              'output_file': str(folder / 'calibration.yaml'), 'gravity': GRAVITY,
              'still_time': STILL_TIME, 'average_window': AVERAGE_WINDOW}
    values.update(parameters)
    node = NodeProcess('nodes.calibrate', str(folder / log), values)
    node.wait_for_log(r'journal', STARTUP)
    return node


def journal(folder, name='calibration.samples.csv'):
    robot = Robot.from_file(ARM_URDF)
    return read_samples(folder / name, robot.joint_names, load_layout(SENSORS).names)


@pytest.fixture
def operator():
    with Session('operator') as session:
        yield Operator(session)


def test_auto_capture_load_parameters_and_services(operator, tmp_path):
    with start(tmp_path) as node:
        operator.connected()
        operator.poses(7)
        assert all(r.successful for r in operator.hang(0.5, (0.0, 0.0, 0.05)))
        operator.poses(7)
        lines = node.wait_for_log(SAMPLE_LINE, WAIT, count=14)
        assert [int(n) for n, _, _ in lines] == list(range(1, 15))   # one per still period
        assert [float(m) for _, m, _ in lines] == [0.0] * 7 + [0.5] * 7
        assert int(lines[-1][2]) >= 6
        samples = journal(tmp_path)
        assert len(samples) == 14
        assert samples.load_kg.tolist() == [0.0] * 7 + [0.5] * 7
        assert samples.load_com[-1] == pytest.approx([0.0, 0.0, 0.05])
        # Each sample's noise: the gauges' own, shrunk by the averaging.
        per_sample = np.median(samples.noise, axis=0) / operator.arm.noise
        assert np.all((per_sample > 0.01) & (per_sample < 1.0)), per_sample

        # One load point only: the last wrist sensor cannot be separated; compute says so.
        answer = operator.call('compute')
        assert answer.success, answer.message
        assert re.search(r's6: NOT identifiable: .*two or more points', answer.message)
        assert ('link inertials: from the URDF: identifying them needs unloaded samples and the '
                'weight at two or more points') in answer.message
        assert os.path.exists(tmp_path / 'calibration.yaml')
        # The report beside it: a PNG, named in the answer.
        assert f'report written to {tmp_path / "calibration.report.png"}' in answer.message
        with open(tmp_path / 'calibration.report.png', 'rb') as f:
            assert f.read(8) == b'\x89PNG\r\n\x1a\n'

        operator.stream(HOLD)
        answer = operator.call('capture')
        assert answer.success and answer.message.startswith('sample 15 (load 0.50 kg)')

        answer = operator.call('reset')
        assert answer.success and 'kept as' in answer.message
        kept = answer.message.split('kept as ')[1].strip()
        assert len(read_samples(kept, operator.robot.joint_names, operator.layout.names)) == 15
        assert len(journal(tmp_path)) == 0
        assert node.alive()


def test_invalid_load_parameters_are_refused(operator, tmp_path):
    with start(tmp_path) as node:
        (result,) = operator.session.call(operator.set_parameters, SetParameters.Request(
            parameters=[Parameter('load_com', value=[0.0, 0.1]).to_parameter_msg()]),
            WAIT).results
        assert not result.successful and '3 finite numbers' in result.reason
        (result,) = operator.session.call(operator.set_parameters, SetParameters.Request(
            parameters=[Parameter('load_mass', value=-1.0).to_parameter_msg()]), WAIT).results
        assert not result.successful
        answer = operator.call('compute')
        assert not answer.success and 'only 0 samples' in answer.message
        assert node.alive()


def test_bad_gauges_give_a_warning_and_no_sample(operator, tmp_path):
    with start(tmp_path) as node:
        operator.connected()
        operator.poses(2, gauges=[1.0] * 7)
        node.wait_for_log('expected 8 gauge readings, got 7', WAIT)
        operator.poses(1)
        assert [int(n) for n, _, _ in node.wait_for_log(SAMPLE_LINE, WAIT)] == [1]
        assert len(journal(tmp_path)) == 1


def test_resume_after_a_crash_loses_no_sample(operator, tmp_path):
    node = start(tmp_path)
    try:
        operator.connected()
        operator.poses(4)
        node.wait_for_log(SAMPLE_LINE, WAIT, count=4)
    finally:
        node.stop(signal.SIGKILL)
    before = journal(tmp_path)
    assert len(before) == 4
    with start(tmp_path, log='restarted.log') as node:
        node.wait_for_log(r'resumed 4 samples from journal', WAIT)
        # The killed node's subscriptions linger in discovery for a while, so matching
        # cannot be awaited: pose until two samples come (bounded).
        for _ in range(MAX_POSES):
            operator.poses(1)
            if len(re.findall(SAMPLE_LINE, node.log())) >= 2:
                break
        numbers = [int(n) for n, _, _ in node.wait_for_log(SAMPLE_LINE, WAIT, count=2)]
        assert numbers == list(range(5, 5 + len(numbers)))
        after = journal(tmp_path)
        assert len(after) == 4 + len(numbers)
        assert after.readings[:4] == pytest.approx(before.readings)
        assert node.stop() == 0   # Ctrl-C: a clean exit


def test_a_journal_for_other_sensors_is_left_alone(tmp_path):
    other = tmp_path / 'calibration.samples.csv'
    other.write_text('stamp,load_kg,q:a,z:x\n0.0,0.0,1.0,2.0\n')
    content = other.read_bytes()
    with NodeProcess('nodes.calibrate', str(tmp_path / 'calibrate.log'), {
            'sensors_file': str(SENSORS), 'urdf_file': str(ARM_URDF),
            'output_file': str(tmp_path / 'calibration.yaml')}) as node:
        assert node.wait(STARTUP) == 2
        assert f'journal {other} was written for other joints or sensors' in node.log()
        assert 'Traceback' not in node.log()
    assert other.read_bytes() == content


def test_recording_failures_fail_the_call_or_go_to_diagnostics(operator, tmp_path):
    """
    A recording path that cannot be written fails ~/record_excitation with the reason.

    One that fails later (a full disk: /dev/full) stops the recording, an ERROR on
    /diagnostics and in the log, with no exception in a callback; joint states without
    velocities in a run with them are counted and said.
    """
    statuses = []    # the node's dynamics status: (level, message, {key: value})
    operator.session.node.create_subscription(
        DiagnosticArray, '/diagnostics', lambda m: statuses.extend(
            (s.level, s.message, {v.key: v.value for v in s.values})
            for s in m.status if s.name == '/calibrate: dynamics'), 10)
    record = operator.session.node.create_client(Trigger, '/calibrate/record_excitation')
    run = tmp_path / 'run.csv'
    (tmp_path / 'a_folder').mkdir()
    run.symlink_to(tmp_path / 'a_folder')
    with start(tmp_path, excitation_file=str(run), auto_capture=False) as node:
        operator.connected()
        answer = operator.session.call(record, Trigger.Request(), WAIT)
        assert not answer.success, answer.message
        assert answer.message == f'cannot record into {run}: Is a directory'

        run.unlink()
        run.symlink_to('/dev/full')
        answer = operator.session.call(record, Trigger.Request(), WAIT)
        assert answer.success, answer.message
        operator.stream(0.5, target=operator.q + 0.05)
        operator.session.spin_until(lambda: any(level == DiagnosticStatus.ERROR
                                                for level, _, _ in statuses), WAIT,
                                    'an ERROR on /diagnostics')
        message = next(m for level, m, _ in statuses if level == DiagnosticStatus.ERROR)
        assert message.startswith(f'~/record_excitation stopped: cannot write {run}: No space '
                                  'left on device'), message
        node.wait_for_log('~/record_excitation stopped: cannot write', WAIT)

        run.unlink()      # a regular file now: the next recording works
        answer = operator.session.call(record, Trigger.Request(), WAIT)
        assert answer.success, answer.message
        statuses.clear()
        for k in range(40):     # moving, one joint state in four without velocities
            operator.q = operator.q + 0.002
            msg = JointState(name=operator.robot.joint_names, position=operator.q.tolist(),
                             velocity=[] if k % 4 == 3 else [0.4] * len(operator.q))
            msg.header.stamp = time_message(clock_seconds(operator.session.node.get_clock()))
            operator.js.publish(msg)
            operator.gauge_pub.publish(Float64MultiArray(data=operator.arm.readings(
                operator.q, rng=operator.noise).tolist()))
            operator.session.spin_for(1.0 / RATE)
        statuses.clear()
        operator.session.spin_until(lambda: statuses, WAIT, 'a status after the stream')
        level, message, values = statuses[-1]
        assert level == DiagnosticStatus.WARN and 'without velocities left out' in message
        # Best-effort topics: most of the 30 with velocities and of the 10 without arrive.
        assert values['recording'] == 'True' and 20 <= int(values['rows']) <= 30, values
        assert 5 <= int(values['rows_without_velocities']) <= 10, values
        assert 'Traceback' not in node.log()
        assert node.alive()
