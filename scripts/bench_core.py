"""
Benchmark of the core estimator step (kinematics, link dynamics, solve), no DDS.

    python scripts/bench_core.py [--calls 5000]
Prints per-call latency percentiles for each model with the links' full dynamics, on a
1 kHz stream of an arm whose every joint sways at 1 rad/s peak (0.3 Hz sinusoids, their
exact velocities and accelerations), alone and with the sensor fault monitor
(core/monitoring/fault_monitor.py, with the node's 40 Hz filter delay) on every sample as the
estimator node runs it, and the load average it ran under; docs/performance.md quotes its
output.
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

from torque_calib_ros.core.calibration.fit import fit_calibration  # noqa: E402
from torque_calib_ros.core.estimation.estimation import WrenchEstimator  # noqa: E402
from torque_calib_ros.core.model.joint_motion import (CAUSAL_BANDWIDTH,  # noqa: E402
                                                      derivative_delay)
from torque_calib_ros.core.model.layout import load_layout  # noqa: E402
from torque_calib_ros.core.model.robot import Robot  # noqa: E402
from torque_calib_ros.core.monitoring.fault_monitor import (FaultMonitor,  # noqa: E402
                                                            MonitorSettings)
from torque_calib_ros.sim import motion, truth  # noqa: E402

TILTED = (0.0, 3.354072, -9.215237)
SPEED = 1.0    # rad/s peak: a briskly moving arm
RATE = 1000.0  # Hz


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
    stamps = np.arange(args.calls) / RATE
    positions, velocities, accelerations = motion.sinusoids(robot, stamps, SPEED, rng)
    wrenches = motion.pushes(stamps, rng)
    readings = np.array([arm.readings(q, wrench_ee=f, velocities=v, accelerations=a, rng=rng)
                         for q, f, v, a in zip(positions, wrenches, velocities,
                                               accelerations)])
    print(f'python {platform.python_version()}, {platform.machine()}, '
          f'{len(samples)} samples, 8 sensors, dynamics=full, {RATE:g} Hz, joints at '
          f'{SPEED:g} rad/s peak, '
          f'load average {os.getloadavg()[0]:.2f} at start')
    print(f'fit_calibration (incl. 5-fold model choice): {fit_s:.2f} s')
    print(f'{"model":<29}{"p50 us":>9}{"p99 us":>9}{"max rate Hz":>13}')
    for model in ('actual_frame', 'compliance'):
        est = WrenchEstimator(robot, cal, model=model, dynamics='full')
        monitor = FaultMonitor(est, cal, MonitorSettings())
        delay = derivative_delay(CAUSAL_BANDWIDTH)

        def system(k):
            return est.linear_system(positions[k], readings[k], velocities=velocities[k],
                                     accelerations=accelerations[k])

        for name, step in ((model, lambda k: est.solve(system(k))),
                           (f'{model} + fault monitor',
                            lambda k: monitor.update(stamps[k], readings[k], system(k),
                                                     motion_delay=delay))):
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
