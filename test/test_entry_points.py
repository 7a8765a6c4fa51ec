"""
The ways in (__main__.py): console scripts pin OpenBLAS as `python -m` does; no numba, one line.

Each case is a fresh Python: what matters happens before numpy or numba is imported.
"""
import os
import re
import subprocess
import sys

from conftest import ROOT
import pytest

from torque_calib_ros.__main__ import NUMBA_MISSING

ENTRIES = ('fit', 'estimate', 'nominal', 'plan', 'identify', 'report', 'calibrate',
           'estimator', 'sim', 'demo')
# OpenBLAS's thread count as the process's numpy loaded it (no threadpoolctl needed).
THREADS = ('import ctypes\n'
           'lib = next(l.split()[-1] for l in open("/proc/self/maps") if "openblas" in l)\n'
           'lib = ctypes.CDLL(lib)\n'
           'count = next(getattr(lib, n) for n in ("scipy_openblas_get_num_threads64_", '
           '"openblas_get_num_threads64_", "openblas_get_num_threads") if hasattr(lib, n))\n')


def python(script, *args, hide=None, env=None, tmp_path=None):
    """Run `script` in a fresh interpreter; `hide`: a module made to fail to import."""
    env = {**{k: v for k, v in os.environ.items() if k != 'OPENBLAS_NUM_THREADS'},
           **(env or {})}
    path = [str(ROOT)]
    if hide:
        fake = tmp_path / 'hidden' / hide
        fake.mkdir(parents=True)
        (fake / '__init__.py').write_text(
            f'raise ModuleNotFoundError("No module named {hide!r}", name={hide!r})\n')
        path.insert(0, str(fake.parent))
    env['PYTHONPATH'] = os.pathsep.join(path)
    return subprocess.run([sys.executable, *script, *args], capture_output=True, text=True,
                          timeout=120, cwd=ROOT, env=env)


def test_every_console_script_goes_through_the_entry_module():
    text = (ROOT / 'setup.py').read_text()
    scripts = dict(re.findall(r"'(\w+) = ([\w.:]+)'", text))
    assert set(scripts) == set(ENTRIES)
    assert {t.partition(':')[0] for t in scripts.values()} == {'torque_calib_ros.__main__'}


@pytest.mark.parametrize('argv', [['-m', 'torque_calib_ros', '--help'],
                                  ['-m', 'torque_calib_ros', 'fit', '--out', 'x']])
def test_without_numba_the_command_line_says_what_to_install(argv, tmp_path):
    done = python(argv, hide='numba', tmp_path=tmp_path)
    assert (done.returncode, done.stderr, done.stdout) == (2, NUMBA_MISSING, '')


@pytest.mark.parametrize('name', ENTRIES)
def test_without_numba_every_executable_says_what_to_install(name, tmp_path):
    script = ('import sys\nimport torque_calib_ros.__main__ as entry\n'
              f'sys.argv = [{name!r}, "--help"]\n'
              f'raise SystemExit(entry.{name}_main())\n')
    done = python(['-c', script], hide='numba', tmp_path=tmp_path)
    if name == 'sim':      # the simulated arm compiles nothing: it runs without numba
        assert done.returncode == 0 and 'Traceback' not in done.stderr, done.stderr
    else:
        assert (done.returncode, done.stderr, done.stdout) == (2, NUMBA_MISSING, '')


@pytest.mark.parametrize('name', ('fit', 'identify', 'plan'))
def test_a_console_script_pins_openblas_to_one_thread(name):
    """As `ros2 run torque_calib_ros fit` runs it: the entry function, before numpy."""
    script = ('import atexit, sys\nimport torque_calib_ros.__main__ as entry\n'
              f'atexit.register(lambda: exec({THREADS!r} + "print(count())", {{}}))\n'
              f'sys.argv = [{name!r}, "--help"]\n'
              f'raise SystemExit(entry.{name}_main())\n')
    done = python(['-c', script])
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == '1'
    # Not by luck: the same interpreter without the entry module takes every core.
    unpinned = python(['-c', 'import numpy\n' + THREADS + 'print(count())'])
    assert unpinned.stdout.strip() == str(len(os.sched_getaffinity(0))), unpinned.stderr


def test_a_threads_setting_of_the_callers_own_is_kept():
    script = ('import atexit, sys\nimport torque_calib_ros.__main__ as entry\n'
              f'atexit.register(lambda: exec({THREADS!r} + "print(count())", {{}}))\n'
              'sys.argv = ["fit", "--help"]\nraise SystemExit(entry.fit_main())\n')
    done = python(['-c', script], env={'OPENBLAS_NUM_THREADS': '2'})
    assert done.stdout.splitlines()[-1] == '2', done.stderr
