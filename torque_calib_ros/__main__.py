"""
Every way in: ``python -m torque_calib_ros fit ...``, and each console script (setup.py).

The command line is torque_calib_ros.tools.cli; `ros2 run torque_calib_ros <executable>`
calls the functions at the end of this module.

This module imports nothing of numpy's or numba's, so that two things happen first:
- the offline commands pin OpenBLAS to one thread before numpy loads it: their linear
  algebra is many small products and factorisations, which its threads slow down (4x to
  17x measured on 2 shared cores, `fit` about 3x, docs/performance.md). A console script
  comes here as `python -m` does, so `ros2 run torque_calib_ros fit` runs as fast;
- a missing numba (the compiled kernels need it) is one line saying what to install, not an
  import traceback, for every command and node, `--help` included.
"""
import importlib
import os
import sys

from torque_calib_ros.tools import EXIT_INPUT

NUMBA_MISSING = ('error: numba is not installed: pip install numba (or apt install '
                 'python3-numba, which rosdep installs for this package)\n')


def pin_blas():
    """One OpenBLAS thread unless the caller chose; effective only before numpy loads."""
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')


def run(target, *args):
    """Import `module:function` and call it with `args`; without numba: one line, exit 2."""
    module, _, function = target.partition(':')
    try:
        entry = getattr(importlib.import_module(module), function)
    except ImportError as e:
        if (e.name or '').partition('.')[0] != 'numba':
            raise
        sys.stderr.write(NUMBA_MISSING)
        return EXIT_INPUT
    return entry(*args)


def command_line(argv=None):
    """`python -m torque_calib_ros ...`: the offline command line."""
    pin_blas()
    return run('torque_calib_ros.tools.cli:main', argv)


def _command(name):
    """Return the console script of one offline command (`ros2 run torque_calib_ros fit`)."""
    def main():
        pin_blas()
        return run('torque_calib_ros.tools.cli:command_main', name)
    return main


def _program(target):
    """Return the console script of a node or the demo: they keep OpenBLAS's default."""
    return lambda: run(target)


fit_main = _command('fit')
estimate_main = _command('estimate')
nominal_main = _command('nominal')
plan_main = _command('plan')
identify_main = _command('identify')
report_main = _command('report')
calibrate_main = _program('torque_calib_ros.nodes.calibrate:main')
estimator_main = _program('torque_calib_ros.nodes.estimator:main')
sim_main = _program('torque_calib_ros.nodes.sim:main')
demo_main = _program('torque_calib_ros.tools.demo.command:main')


if __name__ == '__main__':
    raise SystemExit(command_line())
