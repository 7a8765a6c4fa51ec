"""
Benchmark of the core estimator step (kinematics, link dynamics, solve), no DDS.

    python scripts/bench_core.py [--calls 5000]
Prints per-call latency percentiles for each model with the links' full dynamics (joint
velocities and accelerations given, as on a moving arm), alone and with the sensor fault
monitor (core/fault_monitor.py) on every sample as the estimator node runs it, and the load
average it ran under; docs/performance.md quotes its output.
"""
import argparse
import os
import pathlib
import platform
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from torque_calib_ros.core.estimation import WrenchEstimator  # noqa: E402
from torque_calib_ros.core.fault_monitor import FaultMonitor  # noqa: E402
from torque_calib_ros.core.fit import fit_calibration  # noqa: E402
from torque_calib_ros.core.layout import load_layout  # noqa: E402
from torque_calib_ros.core.robot import Robot  # noqa: E402
from torque_calib_ros.sim import truth  # noqa: E402

TILTED = (0.0, 3.354072, -9.215237)
SPEED = 1.0   # rad/s and rad/s^2: a briskly moving arm


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--calls', type=int, default=5000)
    args = parser.parse_args()
    robot = Robot.from_file(ROOT / 'urdf' / 'arm6.urdf', gravity=TILTED)
    layout = load_layout(ROOT / 'config' / 'sensors.yaml')
    arm = truth.TruthArm(robot, layout, truth.table1_sensors())
    rng = np.random.default_rng(0)
    loads = [(0.0, (0, 0, 0)), (0.5, (0, 0, 0.05)), (0.5, (0.08, 0, 0.03))]
    samples = truth.calibration_samples(arm, truth.random_positions(robot, 100, rng), loads, rng)
    start = time.perf_counter()
    cal = fit_calibration(robot, layout, samples)
    fit_s = time.perf_counter() - start
    positions = truth.random_positions(robot, args.calls, rng)
    velocities = rng.uniform(-SPEED, SPEED, positions.shape)
    accelerations = rng.uniform(-SPEED, SPEED, positions.shape)
    readings = np.array([arm.readings(q, velocities=v, accelerations=a, rng=rng)
                         for q, v, a in zip(positions, velocities, accelerations)])
    print(f'python {platform.python_version()}, {platform.machine()}, '
          f'{len(samples)} samples, 8 sensors, dynamics=full (moving), '
          f'load average {os.getloadavg()[0]:.2f} at start')
    print(f'fit_calibration (incl. 5-fold model choice): {fit_s:.2f} s')
    print(f'{"model":<29}{"p50 us":>9}{"p99 us":>9}{"max rate Hz":>13}')
    for model in ('actual_frame', 'compliance'):
        est = WrenchEstimator(robot, cal, model=model, dynamics='full')
        monitor = FaultMonitor(est, cal)

        def system(k):
            return est.linear_system(positions[k], readings[k], velocities=velocities[k],
                                     accelerations=accelerations[k])

        for name, step in ((model, lambda k: est.solve(system(k))),
                           (f'{model} + fault monitor',
                            lambda k: monitor.update(k * 1e-3, readings[k], system(k)))):
            times = np.empty(args.calls)
            for k in range(args.calls):
                t0 = time.perf_counter()
                step(k)
                times[k] = time.perf_counter() - t0
            p50, p99 = np.percentile(times, [50, 99]) * 1e6
            print(f'{name:<29}{p50:>9.0f}{p99:>9.0f}{1e6 / p50:>13.0f}')
    print(f'load average {os.getloadavg()[0]:.2f} at the end')


if __name__ == '__main__':
    main()
