"""
The estimator node with each momentum form: what `estimate --causal`'s pipeline computes.

A moving arm with driver velocities and pushes on the tool at 200 Hz: the node started with
estimator:=consistent (or observer) publishes, for every gauge sample, the offline
pipeline's wrench of the same stamp to 1e-9 N; /diagnostics states each output's step
delay as the package's step test gives it at the stream's rate; ~/ee_wrench_validity comes
on the wrench's stamps.
"""
from dataclasses import replace

from conftest import ARM_URDF
from geometry_msgs.msg import Vector3Stamped
import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from test_nodes_estimator import Arm, Feed, force, moment, STARTUP
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.momentum import CONSISTENT, OBSERVER
from torque_calib_ros.core.files.calibration_file import read_calibration
from torque_calib_ros.core.session.settings import Settings
from torque_calib_ros.nodes.plumbing.stamps import time_message
from torque_calib_ros.sim import motion
from torque_calib_ros.tools.demo.processes import NodeProcess, Session
from torque_calib_ros.tools.replay import pipeline_of, replay_messages

pytestmark = pytest.mark.ros

RATE = 200.0     # Hz: slow enough that best-effort loopback loses nothing
SAMPLES = 300
BANDWIDTH = 12.5  # Hz
ROUNDING = 1e-9   # N, N m


def key(stamp):
    return stamp.sec, stamp.nanosec


def diagnostic_values(messages, wanted):
    """Return the values of the last status in `messages` that has the key `wanted`."""
    for msg in reversed(messages):
        for status in msg.status:
            values = {v.key: v.value for v in status.values}
            if wanted in values:
                return values
    return None


@pytest.mark.parametrize('kind', [CONSISTENT, OBSERVER])
def test_the_node_runs_the_offline_pipeline_of_each_estimator(tmp_path, kind):
    arm = Arm(tmp_path)
    cal = read_calibration(arm.calibration)
    rng = np.random.default_rng(12)
    t_rel = np.arange(SAMPLES) / RATE
    q, v, a = motion.sinusoids(arm.robot, t_rel, 1.0, rng, frequency=0.8)
    pushes = motion.pushes(t_rel, rng)
    messages, validity = [], []
    with Session('probe_causal_estimators') as session, NodeProcess(
            'nodes.estimator', str(tmp_path / 'estimator.log'),
            {'calibration_file': arm.calibration, 'urdf_file': str(ARM_URDF),
             'gauge_type': 'joint_state', 'estimator': kind,
             'estimator_bandwidth': BANDWIDTH}) as node:
        node.wait_for_log('wrench ON the tool', STARTUP)
        assert f'{kind} estimator: a 10 N contact step' in node.log()
        feed = Feed(session, arm, 'joint_state')
        session.node.create_subscription(Vector3Stamped, 'estimator/ee_wrench_validity',
                                         validity.append, qos_profile_sensor_data)
        session.spin_for(1.0)
        start = feed.now()
        for k in range(SAMPLES):
            z = np.asarray(arm.truth.readings(q[k], wrench_ee=pushes[k], velocities=v[k],
                                              accelerations=a[k], rng=rng))
            # Stamped at the motion's own times, so the gauges are of the arm's dynamics.
            header = time_message(start + t_rel[k])
            t = header.sec + header.nanosec * 1e-9
            msg = JointState(name=arm.robot.joint_names, position=list(q[k]),
                             velocity=list(v[k]))
            msg.header.stamp = header
            feed.js.publish(msg)
            feed.gauges(t, z.tolist())
            messages.append(('joint_state', t, t, q[k].copy(), v[k].copy()))
            messages.append(('gauge', t, t, z, None))
            session.spin_for(1.0 / RATE)
        # Two diagnostics periods: the step test at the stream's own rate is on the second.
        session.spin_for(2.5)
        published = list(feed.out)
        stated = diagnostic_values(feed.diagnostics, 'ee_wrench_delay_50_ms')
    node_wrenches = {key(m.header.stamp): np.concatenate([force(m), moment(m)])
                     for m in published}
    settings = Settings()
    settings = replace(settings, stream=replace(settings.stream, estimator=kind,
                                                estimator_bandwidth=BANDWIDTH))
    pipeline = pipeline_of(WrenchEstimator(arm.robot, cal, moment_about='frame'), cal,
                           arm.robot, settings.stream.bandwidth, True, settings)
    replay = replay_messages(pipeline, messages)
    offline = {key(time_message(t)): w for t, w in zip(replay.stamps, replay.wrenches)
               if np.isfinite(w[0])}
    assert len(node_wrenches) > 0.9 * SAMPLES
    assert set(node_wrenches) <= set(offline)
    worst = max(np.abs(node_wrenches[k] - offline[k]).max() for k in node_wrenches)
    assert worst < ROUNDING
    # The delays the node states are the step test's at the rate it states.
    assert stated is not None and stated['estimator'] == kind
    rate = float(stated['step_test_rate_hz'])
    assert rate == pytest.approx(RATE, rel=0.25)   # the probe's own pace, on 2 cores
    responses = pipeline.step_response(1.0 / rate)[1]
    for name, r in responses.items():
        assert float(stated[f'{name}_delay_50_ms']) == pytest.approx(r.delay * 1e3, abs=0.02)
        assert float(stated[f'{name}_step_gain']) == pytest.approx(1.0, abs=0.01)
    assert validity and {key(m.header.stamp) for m in validity} <= set(node_wrenches)
    assert all(m.vector.x in (0.0, 1.0) and m.vector.y >= 1.0 for m in validity)
