"""
Where the compiled kernels are cached, and that the cache follows every source they reach.

Beside the source, else a user or temporary directory, in a directory named by the hash of
the sources a kernel's machine code can depend on (the kernels it calls in other modules).
"""
import ast
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

from conftest import ROOT
import numba
import pytest

from torque_calib_ros.core import compiled

# Runs one small kernel in a fresh process and says where its cache went.
PROBE = """
import numba
import numpy as np
from torque_calib_ros.core import compiled
from torque_calib_ros.core.estimation.solution_frame import in_frame, ROTATE
wrench, cov = np.empty(6), np.empty((6, 6))
in_frame(ROTATE, np.eye(3), np.zeros(3), np.ones(6), np.eye(6), wrench, cov)
assert (wrench == 1.0).all(), wrench
print(compiled.CACHE_LOCATION)
print(compiled.SOURCE_KEY)
print(compiled.cache_text())
print(numba.config.CACHE_DIR)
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
    name = 'torque_calib_ros-0123456789abcdef'     # the directory of these sources' key
    places = {'package': compiled._CORE / '__pycache__' / name,
              'user': tmp_path / 'user' / 'numba' / name,
              'temporary': tmp_path / 'temporary' / f'torque_calib_ros-numba-{os.getuid()}' / name}
    asked = []

    def can_write(path):
        asked.append(path)
        return any(path == places[name] for name in writable)

    location = compiled.cache_location('0123456789abcdef', can_write)
    tried = list(places.values())
    if expected is None:
        assert location is None and asked == tried
    else:
        assert location == places[expected] and asked == tried[:tried.index(location) + 1]
    # numba's own setting is left alone: the process's other numba code keeps its cache.
    assert numba.config.CACHE_DIR == ''


def test_numba_cache_dir_set_by_the_user_holds_the_keyed_directory(numba_config, tmp_path):
    numba.config.CACHE_DIR = str(tmp_path / 'chosen')

    def never(path):
        raise AssertionError(f"probed {path}: the user's choice is taken as it is")

    location = compiled.cache_location('0123456789abcdef', never)
    assert location == tmp_path / 'chosen' / 'torque_calib_ros-0123456789abcdef'
    assert numba.config.CACHE_DIR == str(tmp_path / 'chosen')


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
    location, key, text, config = done.stdout.splitlines()
    assert pathlib.Path(location) == chosen / f'torque_calib_ros-{key}'
    assert text.startswith(f'compiled kernels cached in {location} (key {key}: the sources')
    assert config == str(chosen)    # restored after the kernels took it
    assert any(name.endswith('.nbi') for _, _, names in os.walk(location) for name in names)


# Two kernels in two modules of a copy of the package, one calling the other; and the same
# pair compiled by numba's own cache, beside them, for comparison.
CALLEE = """\"\"\"A kernel that another module's kernel calls.\"\"\"
{decorator_import}


@{decorator}
def value():
    return {value}
"""
CALLER = """\"\"\"A kernel that calls another module's kernel.\"\"\"
{decorator_import}
from {callee} import value


@{decorator}
def twice():
    return 2.0 * value()
"""
KEYED = {'decorator_import': 'from torque_calib_ros.core.compiled import kernel',
         'decorator': 'kernel'}
PLAIN = {'decorator_import': 'import numba', 'decorator': 'numba.njit(cache=True)'}
# One fresh process: both callers' results, and whether the keyed caller was loaded or compiled.
CALL_BOTH = """
import json, numba
from torque_calib_ros.core import compiled
from torque_calib_ros.core.estimation.probe_caller import twice
import plain_caller
print(json.dumps({'keyed': twice(), 'plain': plain_caller.twice(),
                  'loaded': sum(twice.stats.cache_hits.values()),
                  'compiled': sum(twice.stats.cache_misses.values()),
                  'location': str(compiled.CACHE_LOCATION), 'numba_dir': numba.config.CACHE_DIR,
                  'text': compiled.cache_text()}))
"""


def write_callees(package, plain, value):
    """Write the kernel callee into the copied `package` and numba's own one into `plain`."""
    (package / 'core' / 'model' / 'probe_callee.py').write_text(
        CALLEE.format(value=value, **KEYED))
    (plain / 'plain_callee.py').write_text(CALLEE.format(value=value, **PLAIN))


def write_callers(package, plain):
    """Write the callers: once, so that only the callees change."""
    (package / 'core' / 'estimation' / 'probe_caller.py').write_text(
        CALLER.format(callee='torque_calib_ros.core.model.probe_callee', **KEYED))
    (plain / 'plain_caller.py').write_text(CALLER.format(callee='plain_callee', **PLAIN))


def call_both(tmp_path):
    """Run CALL_BOTH in a fresh process, the caches beside the sources (no NUMBA_CACHE_DIR)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith('NUMBA_')}
    env.update(PYTHONPATH=os.pathsep.join([str(tmp_path / 'installed'), str(tmp_path / 'plain')]))
    done = subprocess.run([sys.executable, '-c', CALL_BOTH], env=env, capture_output=True,
                          text=True, timeout=240, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_a_caller_recompiles_when_only_its_callee_changes(tmp_path):
    """An upgrade that changes a kernel another module's kernel calls: the caller is new."""
    package = tmp_path / 'installed' / 'torque_calib_ros'
    shutil.copytree(ROOT / 'torque_calib_ros', package,
                    ignore=shutil.ignore_patterns('__pycache__'))
    (tmp_path / 'plain').mkdir()
    write_callers(package, tmp_path / 'plain')
    write_callees(package, tmp_path / 'plain', 1.0)
    first = call_both(tmp_path)
    assert first['keyed'] == first['plain'] == 2.0
    assert (first['compiled'], first['loaded']) == (1, 0)
    location = pathlib.Path(first['location'])
    assert location.parent == package / 'core' / '__pycache__'
    assert location.name == f'torque_calib_ros-{compiled.source_key(package / "core")[0]}'
    assert first['text'].startswith(f'compiled kernels cached in {location} (key ')
    assert first['numba_dir'] == ''       # numba's own setting: the plain pair's cache

    again = call_both(tmp_path)           # the same sources: loaded, nothing compiled
    assert (again['keyed'], again['compiled'], again['loaded']) == (2.0, 0, 1)
    assert again['location'] == first['location']

    write_callees(package, tmp_path / 'plain', 3.0)      # the callers' files untouched
    upgraded = call_both(tmp_path)
    assert (upgraded['keyed'], upgraded['compiled'], upgraded['loaded']) == (6.0, 1, 0)
    # numba's own cache keeps the caller it compiled with the old callee: what the key is for.
    assert upgraded['plain'] == 2.0
    assert upgraded['location'] != first['location']
    assert location.is_dir()              # used a moment ago: maybe by a process still running

    hours_ago = time.time() - 2 * 3600.0
    os.utime(location, (hours_ago, hours_ago))
    later = call_both(tmp_path)           # the new cache loads; the unused old one is gone
    assert (later['keyed'], later['compiled'], later['loaded']) == (6.0, 0, 1)
    assert later['location'] == upgraded['location'] and not location.exists()


def ast_imports(source):
    """Every module name that `source` imports, read by Python's own parser."""
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, 'a relative import: the scan of the key reads absolute ones'
            names |= {node.module} | {f'{node.module}.{alias.name}' for alias in node.names}
    return names


def test_the_key_holds_every_module_a_kernel_can_reach():
    """The key's quick scan finds the same modules as Python's parser: none missed."""
    sources = compiled.core_sources()
    key, modules = compiled.source_key()
    imports = {name: ast_imports(source) for name, source in sources.items()}
    reached = {name for name, names in imports.items()
               if 'torque_calib_ros.core.compiled' in names
               or any(n.split('.')[0] == 'numba' for n in names)}
    todo = list(reached)
    while todo:
        new = imports[todo.pop()] & sources.keys() - reached
        reached |= new
        todo += new
    assert modules == sorted(reached)
    assert {'torque_calib_ros.core.compiled', 'torque_calib_ros.core.model.load_kernel',
            'torque_calib_ros.core.estimation.sensor_rows'} <= reached


def test_the_scan_reads_every_form_of_import():
    text = """
from torque_calib_ros.core.model.segments import (IGNORED,
                                                    Segmenter as S)
import torque_calib_ros.core.errors as errors
from torque_calib_ros.core import compiled
from numba.extending import intrinsic


def late():
    from torque_calib_ros.core.model.load_kernel import loads_one
    return loads_one
"""
    assert compiled.imported(text) == ast_imports(text) | {
        'torque_calib_ros.core.model.segments.as', 'torque_calib_ros.core.model.segments.S'}


def test_the_key_follows_the_sources_that_kernels_reach_only(tmp_path):
    """A change in a module a kernel reaches is a new key; elsewhere, or another place, not."""
    for place in ('one', 'two'):
        shutil.copytree(ROOT / 'torque_calib_ros' / 'core', tmp_path / place / 'torque_calib_ros'
                        / 'core', ignore=shutil.ignore_patterns('__pycache__'))
    core = tmp_path / 'one' / 'torque_calib_ros' / 'core'
    key, modules = compiled.source_key(core)
    assert compiled.source_key(tmp_path / 'two' / 'torque_calib_ros' / 'core') == (key, modules)
    # errors.py defines no kernel, but kernel modules import it: its values can be in them.
    assert 'torque_calib_ros.core.errors' in modules
    errors = core / 'errors.py'
    errors.write_text(errors.read_text() + '\nLIMIT = 1.0\n')
    changed, _ = compiled.source_key(core)
    assert changed != key
    outside = sorted(set(compiled.core_sources(core)) - set(modules))
    assert 'torque_calib_ros.core.monitoring.fault_monitor' in outside
    monitor = core / 'monitoring' / 'fault_monitor.py'
    monitor.write_text(monitor.read_text() + '\nLIMIT = 1.0\n')
    assert compiled.source_key(core)[0] == changed
    (core / 'files' / 'new_kernel.py').write_text(
        '"""A new kernel module."""\nfrom torque_calib_ros.core.compiled import kernel\n')
    newer, with_new = compiled.source_key(core)
    assert newer != changed and 'torque_calib_ros.core.files.new_kernel' in with_new


def test_kernels_are_made_only_under_core():
    """The key reads core/ only: a kernel anywhere else would escape it."""
    users = []
    for path in (ROOT / 'torque_calib_ros').rglob('*.py'):
        if compiled._CORE in path.parents or path.parent == compiled._CORE:
            continue
        text = path.read_text(encoding='utf-8')
        names = compiled.imported(text)
        if any(n.startswith('numba') or n.startswith('torque_calib_ros.core.compiled.kernel')
               for n in names) or 'compiled.kernel' in text:
            users.append(str(path.relative_to(ROOT)))
    assert users == []


# A fresh process: the estimator's warm-up and the stream's rehearsal, then a real stream
# (joint states with and without velocities, a held pose, a jump, a fault): prints every
# kernel that had to compile (or load) a signature after the rehearsal.
FIRST_MESSAGES = """
import numba, numpy as np, sys
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.stream import PUBLISHED
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.core.session.pipeline import Pipeline
from torque_calib_ros.sim import truth
robot = Robot.from_file('urdf/arm6.urdf', gravity=(0.0, 3.354, -9.215))
arm = truth.TruthArm(robot, load_layout('config/sensors.yaml'), truth.table1_sensors())
cal = arm.oracle_calibration()
estimator = WrenchEstimator(robot, cal)
estimator.warm_up(calls=0)

live = Pipeline(estimator, cal, SegmentRule.of(robot))
live.rehearse()
segments = live.stream.segments
assert segments is None or segments.segment == -1, 'the rehearsal touched the stream'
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
