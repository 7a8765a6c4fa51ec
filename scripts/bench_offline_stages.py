"""
Where `estimate`'s time goes above its start-up: each stage, and the wrench's kernels per row.

    python scripts/bench_offline_stages.py --calibration CAL.yaml --samples CSV [--runs 3]
In one process whose kernels are loaded (a 2-row warm-up first), each run times the stages
of `estimate` on the file as tools/commands/estimate.py runs them (zero-phase): reading the
CSV, the joint motion, the wrench of every row (estimate_many, on the threads
over_blocks uses), formatting the output; then, on one thread, the wrench's parts a block
at a time: the kinematics and loads, the rows of A F = y, the weighted solve (the geometric
condition and the inverse), the change of frame. docs/performance.md quotes its output.
"""
import argparse
import os
import pathlib
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')   # as the commands run (__main__.py)

import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from torque_calib_ros.core.estimation import estimation_many  # noqa: E402
from torque_calib_ros.core.estimation.estimation import WrenchEstimator  # noqa: E402
from torque_calib_ros.core.files.calibration_file import read_calibration  # noqa: E402
from torque_calib_ros.core.files.samples import format_blocks, read_samples  # noqa: E402
from torque_calib_ros.core.model.file_motion import joint_motion_of  # noqa: E402
from torque_calib_ros.core.model.joint_motion import DEFAULT_BANDWIDTH  # noqa: E402
from torque_calib_ros.core.model.kinematics_many import BLOCK  # noqa: E402
from torque_calib_ros.core.model.robot import Robot  # noqa: E402
from torque_calib_ros.core.model.segments import SegmentRule  # noqa: E402
from torque_calib_ros.tools.validation import TRUTH_COLUMNS  # noqa: E402

FORMATS = ['%r'] + ['%.12g'] * 6 + ['%.4g'] + ['%.3g'] * 6   # estimate's output columns


def stages(estimator, robot, path):
    """Run estimate's stages on `path`: ({stage: seconds}, rows, the inputs)."""
    times, start = {}, time.perf_counter()

    def lap(name):
        nonlocal start
        now = time.perf_counter()
        times[name], start = now - start, now
    samples = read_samples(path, robot.joint_names, estimator.sensor_names, loads=False,
                           extra=TRUTH_COLUMNS)
    lap('read')
    motion = joint_motion_of(samples, 'full', DEFAULT_BANDWIDTH, SegmentRule.of(robot),
                             estimator.loads.has_inertia)
    lap('motion')
    est = estimator.estimate_many(samples.positions, samples.readings,
                                  velocities=motion.velocities,
                                  accelerations=motion.accelerations)
    lap('wrench')
    std = np.sqrt(np.clip(np.diagonal(est.covariance, axis1=1, axis2=2), 0.0, None))
    table = np.column_stack([samples.stamp, est.wrench, est.condition, std])
    ''.join(format_blocks(['c'] * table.shape[1], table, FORMATS))
    lap('format')
    return times, len(samples), (samples, motion)


def wrench_parts(estimator, samples, motion):
    """Time the wrench's kernels on one thread, a block at a time: {part: seconds}."""
    e, parts = estimator, dict.fromkeys(('kinematics', 'rows', 'solve', 'frame'), 0.0)
    positions, readings, v, a = estimation_many.check_many(
        e, samples.positions, samples.readings, motion.velocities, motion.accelerations)
    for first in range(0, len(positions), BLOCK):
        block = slice(first, first + BLOCK)
        t0 = time.perf_counter()
        kin = e.batch.evaluate(positions[block], v[block], a[block])
        t1 = time.perf_counter()
        rows, y = estimation_many.systems(e, kin, readings[block], v[block])
        t2 = time.perf_counter()
        x, x_cov, _, _ = e.solver.solve_many(rows, y, e.sigma)
        t3 = time.perf_counter()
        e.solution_frame.many(kin.ee_rotation, kin.ee_position, x, x_cov)
        t4 = time.perf_counter()
        for part, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            parts[part] += dt
    return parts


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--urdf', default=str(ROOT / 'urdf' / 'arm6.urdf'))
    parser.add_argument('--calibration', required=True)
    parser.add_argument('--samples', required=True)
    parser.add_argument('--runs', type=int, default=3)
    args = parser.parse_args()
    cal = read_calibration(args.calibration)
    robot = Robot.from_file(args.urdf, gravity=cal.gravity, locked_joints=cal.locked_joints)
    estimator = WrenchEstimator(robot, cal)
    print(f'python {sys.version.split()[0]}, {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.2f} at start; {args.samples}')
    warm = ROOT / 'config' / 'example' / 'validation_samples.csv'
    stages(estimator, robot, warm)      # every kernel loaded before anything is timed
    for run in range(args.runs):
        times, rows, inputs = stages(estimator, robot, args.samples)
        parts = wrench_parts(estimator, *inputs)
        print(f'run {run + 1}: {rows} rows: ' + ', '.join(
            f'{name} {1e3 * s:.0f} ms' for name, s in times.items()) + '; one thread: ' +
            ', '.join(f'{name} {1e6 * s / rows:.2f} us/row' for name, s in parts.items()))
    print(f'load average {os.getloadavg()[0]:.2f} at the end')


if __name__ == '__main__':
    main()
