"""The calibrate node's ~/record_excitation and ~/identify_dynamics over DDS, end to end."""
from dataclasses import replace
import re
import time

from conftest import ARM_URDF, SENSORS
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.files.samples import read_samples
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, time_message
from torque_calib_ros.sim import motion
from torque_calib_ros.sim.routine import mount_gravity
from torque_calib_ros.sim.truth import table1_sensors, TruthArm
from torque_calib_ros.tools.demo.processes import NodeProcess, Session

pytestmark = pytest.mark.ros

STARTUP = 30.0
WAIT = 10.0
IDENTIFY_WAIT = 180.0
RATE = 200.0          # Hz
SECONDS = 10.0
GRAVITY = list(mount_gravity(20.0))
OFFSET_NM = 2.0
# The identification runs off the executor: the call answers at once, diagnostics go on.
ANSWER_WAIT = 2.0     # s
DYNAMICS_STATUS = '/calibrate: dynamics'


def test_a_recorded_run_identifies_the_arms_dynamics(tmp_path):
    robot = Robot.from_file(ARM_URDF, gravity=GRAVITY)
    layout = robot.resolve_sensors(load_layout(SENSORS))
    arm = TruthArm(robot, layout, table1_sensors())
    arm.joint_terms(OFFSET_NM, 0.0, 0.0, np.random.default_rng(0))
    # What ~/compute would have written from static samples: the sensors, without offsets.
    write_calibration(tmp_path / 'calibration.yaml',
                      replace(arm.oracle_calibration(), gravity=np.array(GRAVITY)))
    rng = np.random.default_rng(1)
    stamps = np.arange(int(SECONDS * RATE)) / RATE
    parts = [motion.sinusoids(robot, stamps, 0.6, rng, frequency=f) for f in (0.25, 0.6)]
    q = parts[0][0] + parts[1][0] - parts[1][0].mean(axis=0)
    v = parts[0][1] + parts[1][1]
    a = parts[0][2] + parts[1][2]
    values = {'sensors_file': str(SENSORS), 'urdf_file': str(ARM_URDF),
              'output_file': str(tmp_path / 'calibration.yaml'), 'gravity': GRAVITY,
              'auto_capture': False}
    with Session('operator') as session, NodeProcess(
            'nodes.calibrate', str(tmp_path / 'calibrate.log'), values) as node:
        node.wait_for_log(r'journal', STARTUP)
        js = session.node.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
        gauges = session.node.create_publisher(Float64MultiArray, 'gauges',
                                               qos_profile_sensor_data)
        calls = {name: session.node.create_client(Trigger, f'/calibrate/{name}')
                 for name in ('record_excitation', 'identify_dynamics')}
        session.spin_until(lambda: js.get_subscription_count() > 0
                           and gauges.get_subscription_count() > 0, WAIT, 'subscribing')
        answer = session.call(calls['identify_dynamics'], Trigger.Request(), WAIT)
        assert not answer.success and answer.message.startswith('nothing recorded')
        answer = session.call(calls['record_excitation'], Trigger.Request(), WAIT)
        assert answer.success, answer.message
        for k in range(len(stamps)):
            msg = JointState(name=robot.joint_names, position=q[k].tolist(),
                             velocity=v[k].tolist())
            msg.header.stamp = time_message(clock_seconds(session.node.get_clock()))
            js.publish(msg)
            gauges.publish(Float64MultiArray(data=arm.readings(
                q[k], rng=rng, velocities=v[k], accelerations=a[k]).tolist()))
            session.spin_for(1.0 / RATE)
        statuses = []     # (arrival, {key: value}) of the node's dynamics status
        session.node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda m: statuses.extend(
                (time.monotonic(), {'level': s.level, **{v.key: v.value for v in s.values}})
                for s in m.status if s.name == DYNAMICS_STATUS), 10)
        start = time.monotonic()
        answer = session.call(calls['identify_dynamics'], Trigger.Request(), ANSWER_WAIT)
        answered = time.monotonic() - start
        assert answer.success and answer.message.startswith('started'), answer.message
        again = session.call(calls['identify_dynamics'], Trigger.Request(), ANSWER_WAIT)
        assert not again.success and again.message.startswith('already identifying')
        session.spin_until(lambda: any(s['identification'] in ('done', 'failed')
                                       for _, s in statuses),
                           IDENTIFY_WAIT, 'the identification to end')
        done = next(s for _, s in statuses if s['identification'] in ('done', 'failed'))
        running = [t for t, s in statuses if s['identification'] == 'running']
        result = done['identification_result']
        assert done['level'] == DiagnosticStatus.OK and done['identification'] == 'done', result
        # Measured: answered in about 0.01 s; 1 Hz diagnostics throughout the 10-25 s.
        assert answered < ANSWER_WAIT
        assert len(running) >= 3 and np.max(np.diff(running)) < 2.5, running
        assert re.search(r'identify_dynamics done after [\d.]+ s', node.log())
        chosen = re.search(r'chosen: inertia\+offsets\S* \(([\d.]+) N held out, the URDF '
                           r'([\d.]+) N\)', result)
        assert chosen, result
        assert float(chosen[1]) < 0.2 * float(chosen[2])
        assert node.alive()
    recorded = read_samples(tmp_path / 'calibration.excitation.csv', robot.joint_names,
                            layout.names, loads=False)
    assert 0.9 * len(stamps) <= len(recorded) <= len(stamps)
    assert recorded.velocities is not None
    cal = read_calibration(tmp_path / 'calibration.dynamics.yaml')
    assert cal.dynamics.data['file'] == 'calibration.excitation.csv'
    assert 'offsets' in cal.dynamics.terms and len(cal.dynamics.bodies) == 6
