"""Where the compiled kernels are cached: beside the source, else a user or temporary one."""
import os
import pathlib
import subprocess
import sys
import tempfile

from conftest import ROOT
import numba
import pytest

from torque_calib_ros.core import compiled

# Runs one small kernel in a fresh process and says where its cache went.
PROBE = """
import numpy as np
from torque_calib_ros.core import compiled
from torque_calib_ros.core.estimation.solution_frame import in_frame, ROTATE
wrench, cov = np.empty(6), np.empty((6, 6))
in_frame(ROTATE, np.eye(3), np.zeros(3), np.ones(6), np.eye(6), wrench, cov)
assert (wrench == 1.0).all(), wrench
print(compiled.CACHE_LOCATION)
print(compiled.cache_text())
"""


@pytest.fixture
def numba_config():
    """Keep numba's cache directory as it was, restored after the test."""
    before = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = ''
    yield
    numba.config.CACHE_DIR = before


@pytest.mark.parametrize('writable, expected', [
    ({'package', 'user', 'temporary'}, 'package'),
    ({'user', 'temporary'}, 'user'),       # a read-only install
    ({'temporary'}, 'temporary'),          # and a read-only home
    (set(), None)])                        # nothing: compiled in memory, never an error
def test_cache_falls_back_to_a_writable_directory(numba_config, monkeypatch, tmp_path,
                                                  writable, expected):
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'user'))
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path / 'temporary'))
    places = {'package': compiled._PACKAGE / 'core' / '__pycache__',
              'user': tmp_path / 'user' / 'numba',
              'temporary': tmp_path / 'temporary' / f'torque_calib_ros-numba-{os.getuid()}'}
    asked = []

    def can_write(path):
        asked.append(path)
        return any(path == places[name] for name in writable)

    location = compiled.cache_location(can_write)
    if expected is None:
        assert location is None and numba.config.CACHE_DIR == ''
        assert asked == list(places.values())
    elif expected == 'package':
        assert location == compiled._PACKAGE / '**' / '__pycache__'
        assert numba.config.CACHE_DIR == ''   # numba's own default, beside each source
    else:
        assert location == places[expected] and numba.config.CACHE_DIR == str(location)


def test_without_a_cache_the_kernels_still_compile(monkeypatch):
    monkeypatch.setattr(compiled, 'CACHE_LOCATION', None)

    def twice(x):
        return 2.0 * x

    assert compiled.kernel(twice)(1.5) == 3.0
    assert compiled.cache_text() == ('compiled kernels: no writable cache directory, '
                                     'compiled at every start')


def test_writable_is_false_for_a_file(tmp_path):
    (tmp_path / 'file').write_text('')
    assert compiled.writable(tmp_path / 'cache')
    assert not compiled.writable(tmp_path / 'file' / 'cache')


def test_numba_cache_dir_is_the_users_choice(tmp_path):
    chosen = tmp_path / 'chosen'
    env = {k: v for k, v in os.environ.items() if not k.startswith('NUMBA_')}
    env.update(PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(chosen))
    done = subprocess.run([sys.executable, '-c', PROBE], env=env, capture_output=True,
                          text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    location, text = done.stdout.splitlines()
    assert pathlib.Path(location) == chosen
    assert text == f'compiled kernels cached in {chosen}'
    assert any(name.endswith('.nbi') for _, _, names in os.walk(chosen) for name in names)


# A fresh process: the estimator's warm-up and the stream's rehearsal, then a real stream
# (joint states with and without velocities, a held pose, a jump, a fault): prints every
# kernel that had to compile (or load) a signature after the rehearsal.
FIRST_MESSAGES = """
import numba, numpy as np, sys
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.pairing import PairingBuffer
from torque_calib_ros.core.estimation.stream import PUBLISHED, StreamEstimate
from torque_calib_ros.core.model.joint_motion import CAUSAL_BANDWIDTH
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.core.monitoring.fault_monitor import FaultMonitor, MonitorSettings
from torque_calib_ros.sim import truth
robot = Robot.from_file('urdf/arm6.urdf', gravity=(0.0, 3.354, -9.215))
arm = truth.TruthArm(robot, load_layout('config/sensors.yaml'), truth.table1_sensors())
cal = arm.oracle_calibration()
estimator = WrenchEstimator(robot, cal)
estimator.warm_up(calls=0)

def stream():
    return StreamEstimate(estimator, FaultMonitor(estimator, cal, MonitorSettings()),
                          SegmentRule.of(robot), CAUSAL_BANDWIDTH, PairingBuffer(0.005, 0.1),
                          0.002)

live = stream()
live.rehearse(FaultMonitor(estimator, cal, MonitorSettings()))
assert live.segments is None or live.segments.segment == -1, 'the rehearsal touched the stream'
kernels = {name + '.' + attr: f for name, module in list(sys.modules.items())
           if name.startswith('torque_calib_ros') for attr, f in vars(module).items()
           if isinstance(f, numba.core.registry.CPUDispatcher)}
before = {k: len(f.signatures) for k, f in kernels.items()}
rng = np.random.default_rng(1)
published = 0
for k in range(400):
    t = 1.0 + k * 1e-3
    q = 0.3 * np.sin(t + np.arange(6)) + (0.5 if k >= 300 else 0.0)   # a jump at 300
    v = 0.3 * np.cos(t + np.arange(6))
    z = arm.readings(q, wrench_ee=np.array([1.0, 2.0, 3.0, 0.1, 0.0, 0.0]), velocities=v,
                     accelerations=-0.3 * np.sin(t + np.arange(6)), rng=rng)
    if k >= 350:
        z[2] = 1e300                                                   # an absurd gauge
    live.joint_state(t, t, q if k % 50 else q + 0.0, None if k < 200 else v)
    published += live.gauge(z, t, t).kind == PUBLISHED
print(published)
print(*sorted(k for k, f in kernels.items() if len(f.signatures) != before[k]))
for k, f in kernels.items():
    if len(f.signatures) != before[k]:
        print(k, f.signatures, file=sys.stderr)
"""


def test_no_kernel_compiles_after_the_rehearsal():
    """The node's warm-up and rehearsal leave nothing for the first real messages to compile."""
    done = subprocess.run([sys.executable, '-c', FIRST_MESSAGES], capture_output=True,
                          text=True, timeout=600, cwd=ROOT,
                          env={**os.environ, 'PYTHONPATH': str(ROOT)})
    assert done.returncode == 0, done.stderr
    published, compiled_after = done.stdout.splitlines()[-2:]
    assert int(published) > 300, done.stdout
    assert compiled_after == '', f'compiled at the first messages: {compiled_after}'
