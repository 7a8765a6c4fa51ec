"""The node's per-sample result is the offline estimator's on the same inputs."""
from conftest import ARM_URDF
import numpy as np
import pytest
from test_nodes_estimator import Arm, Feed, force, moment, STARTUP, WAIT

from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.files.calibration_file import read_calibration
from torque_calib_ros.nodes.plumbing.stamps import time_message
from torque_calib_ros.tools.demo.processes import NodeProcess, Session

pytestmark = pytest.mark.ros

SAMPLES = 12
RESEND = 0.2      # s before a sample is sent again (best-effort transport)
# Noiseless gauges: every weighting (the node's live noise, the calibration's) gives the
# same solution, so what differs is rounding only.
ROUNDING = 1e-9   # N, N m


def test_each_published_wrench_is_the_offline_estimate_of_its_inputs(tmp_path):
    arm = Arm(tmp_path)
    offline = WrenchEstimator(arm.robot, read_calibration(arm.calibration),
                              moment_about='frame')
    rng = np.random.default_rng(5)
    with Session('probe_offline') as session, NodeProcess('nodes.estimator', str(
            tmp_path / 'estimator.log'), {'calibration_file': arm.calibration,
                                          'urdf_file': str(ARM_URDF),
                                          'gauge_type': 'joint_state',
                                          # Each sample jumps to a new pose: read as motion
                                          # it would be differentiated; the moving case is
                                          # test_nodes_dynamics.py's.
                                          'dynamics': 'static'}) as node:
        node.wait_for_log('wrench ON the tool', STARTUP)
        feed = Feed(session, arm, 'joint_state')
        for k in range(SAMPLES):
            q = np.array([0.3, -1.2, 1.4, -0.9, 1.1, 0.4]) + rng.uniform(-0.3, 0.3, 6)
            push = np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-0.3, 0.3, 3)])
            readings = arm.gauges(push, q)
            stamps = []

            def back():
                now = feed.now()
                stamps.append(time_message(now))
                feed.joints(now, q)
                feed.gauges(now, readings)
                feed.session.spin_for(RESEND)
                return any(m.header.stamp in stamps for m in feed.out)
            session.spin_until(back, WAIT, f'the wrench of sample {k}')
            msg = next(m for m in feed.out if m.header.stamp in stamps)
            expected = offline.estimate(q, readings).wrench
            np.testing.assert_allclose(np.concatenate([force(msg), moment(msg)]), expected,
                                       rtol=0, atol=ROUNDING)
            np.testing.assert_allclose(expected, push, rtol=0, atol=1e-6)
