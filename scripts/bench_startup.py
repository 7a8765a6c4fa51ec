"""
Start-up cost of the compiled kernels: an estimator made and warmed up, cold and warm cache.

    python scripts/bench_startup.py [--runs 3]
Each run is a fresh process (the estimator node's start: the robot, the calibration, the
estimator, WrenchEstimator.warm_up) with NUMBA_CACHE_DIR at a new empty directory (cold:
every kernel compiled) and then again at the same one (warm: loaded from the cache);
the floor is the same process with the kernels' first calls left out (the imports and the
models alone). docs/performance.md quotes its output.
"""
import argparse
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

PROCESS = """
import sys, time
start = time.perf_counter()
import numpy as np
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.sim import truth
robot = Robot.from_file('urdf/arm6.urdf')
arm = truth.TruthArm(robot, load_layout('config/sensors.yaml'), truth.table1_sensors())
estimator = WrenchEstimator(robot, arm.oracle_calibration())
made = time.perf_counter() - start
ready, step = estimator.warm_up(calls=0) if sys.argv[1] == 'warm_up' else (0.0, 0.0)
print(made, ready)
"""


def run(cache, what):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    start = time.perf_counter()
    out = subprocess.run([sys.executable, '-c', PROCESS, what], env=env, cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout.split()
    return time.perf_counter() - start, float(out[0]), float(out[1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--runs', type=int, default=3)
    args = parser.parse_args()
    rows = {'floor (no kernel called)': [], 'cold cache': [], 'warm cache': []}
    for _ in range(args.runs):
        with tempfile.TemporaryDirectory() as cache:
            rows['floor (no kernel called)'].append(run(cache, 'none'))
            rows['cold cache'].append(run(cache, 'warm_up'))
            rows['warm cache'].append(run(cache, 'warm_up'))
    print(f'load average {os.getloadavg()[0]:.2f}; median of {args.runs} runs')
    print(f'{"":<26}{"process [s]":>12}{"imports+models [s]":>20}{"warm_up [s]":>13}')
    for name, values in rows.items():
        total, made, ready = (statistics.median(v) for v in zip(*values))
        print(f'{name:<26}{total:>12.2f}{made:>20.2f}{ready:>13.2f}')


if __name__ == '__main__':
    main()
