"""Every node executable answers --help with its parameters, without starting DDS."""
import subprocess
import sys

import pytest

from torque_calib_ros.tools.demo.processes import node_environment

pytestmark = pytest.mark.ros
TIMEOUT = 60.0


@pytest.mark.parametrize('module, parameter', [
    ('nodes.calibrate', 'still_velocity'), ('nodes.estimator', 'stale_timeout'),
    ('nodes.sim', 'mount_tilt'), ('tools.demo', '--poses-per-load')])
def test_help(module, parameter):
    done = subprocess.run([sys.executable, '-m', f'torque_calib_ros.{module}', '--help'],
                          capture_output=True, text=True, timeout=TIMEOUT,
                          env=node_environment())
    assert done.returncode == 0, done.stderr
    assert parameter in done.stdout


def test_malformed_ros_arguments_are_a_usage_error():
    done = subprocess.run([sys.executable, '-m', 'torque_calib_ros.nodes.sim', '--ros-args',
                           '-p', 'rate:='], capture_output=True, text=True, timeout=TIMEOUT,
                          env=node_environment())
    assert done.returncode == 2
    assert 'Traceback' not in done.stderr
