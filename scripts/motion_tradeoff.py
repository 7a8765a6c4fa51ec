#!/usr/bin/env python3
"""
Phantom force against delay on a recorded run without contact, for each causal estimator.

    python scripts/motion_tradeoff.py --run RUN.csv --urdf U --calibration NOMINAL.yaml

RUN.csv is a samples file (stamp, q:, v:, z: columns) of an arm moving with nothing
touching it; the calibration is its sensors' (nominal, or fitted). The first --split of the
rows is identified (the identify command, its defaults), the rest is replayed through the
estimator node's pipeline (estimate --causal's) once per configuration. For each output the
phantom force is what it reads there: the RMS of |F| (and per axis), over rows whose
condition is below --max-condition. Each output's 50 % delay and 10-90 % rise are the
package's own step test at the run's rate (core/session/step_test.py). A markdown table
goes to stdout; docs/dynamics.md carries the one of the real Franka Panda run.

Configurations: ESTIMATOR:BANDWIDTH:FILTER_HZ[:DIFFERENTIATION_HZ], e.g. consistent:20:10
(the estimator's bandwidth, ee_wrench_filtered's cutoff, the joint-motion filters').
"""
import argparse
from dataclasses import replace
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from torque_calib_ros.core.contact.lowpass import LowPass  # noqa: E402
from torque_calib_ros.core.estimation.estimation import WrenchEstimator  # noqa: E402
from torque_calib_ros.core.estimation.estimation_many import force_rms  # noqa: E402
from torque_calib_ros.core.estimation.momentum import (ESTIMATORS,  # noqa: E402
                                                       INVERSE_DYNAMICS)
from torque_calib_ros.core.files.calibration_file import read_calibration  # noqa: E402
from torque_calib_ros.core.files.samples import read_samples  # noqa: E402
from torque_calib_ros.core.model.file_motion import joint_motion_of  # noqa: E402
from torque_calib_ros.core.model.joint_motion import (CAUSAL_BANDWIDTH,  # noqa: E402
                                                      DEFAULT_BANDWIDTH)
from torque_calib_ros.core.model.robot import Robot  # noqa: E402
from torque_calib_ros.core.model.segments import SegmentRule  # noqa: E402
from torque_calib_ros.core.session.settings import Settings  # noqa: E402
from torque_calib_ros.tools.replay import pipeline_of, replay_samples  # noqa: E402

DEFAULT_CONFIGS = (
    f'{INVERSE_DYNAMICS}:0:10', f'{INVERSE_DYNAMICS}:0:7.35:20',
    'consistent:30:10', 'consistent:20:10', 'consistent:15:10', 'consistent:9.55:10',
    'observer:7.35:10', 'observer:15:15',
)


def configuration(text):
    parts = text.split(':')
    if len(parts) not in (3, 4) or parts[0] not in ESTIMATORS:
        raise argparse.ArgumentTypeError(f'{text!r}: ESTIMATOR:BANDWIDTH:FILTER_HZ'
                                         '[:DIFFERENTIATION_HZ], ESTIMATOR one of '
                                         + ', '.join(ESTIMATORS))
    try:
        numbers = [float(p) for p in parts[1:]]
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: the bandwidths must be numbers') from None
    return (parts[0], *numbers, *([CAUSAL_BANDWIDTH] if len(parts) == 3 else []))


def split_run(path, share, folder):
    """Write the first `share` of the rows and the rest as two files: -> their paths."""
    with open(path) as f:
        head, *rows = f.read().splitlines()
    k = int(len(rows) * share)
    paths = []
    for name, part in (('identify.csv', rows[:k]), ('judge.csv', rows[k:])):
        paths.append(os.path.join(folder, name))
        with open(paths[-1], 'w') as f:
            f.write('\n'.join([head] + part) + '\n')
    return paths


def phantom(forces, good):
    """-> (RMS of |F|, RMS per axis) [N] of the rows kept: |F| RMS is sqrt(3) x force_rms."""
    f = forces[good]
    per_axis = force_rms(f[np.isfinite(f).all(axis=1)])
    return math.sqrt(3.0) * per_axis, per_axis


def main():
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument('--run', required=True, help='samples CSV of a run without contact')
    p.add_argument('--urdf', required=True)
    p.add_argument('--calibration', required=True, help="the sensors' calibration (nominal)")
    p.add_argument('--identified', help='an identify output to use instead of identifying')
    p.add_argument('--split', type=float, default=0.6, help='share of the rows identified')
    p.add_argument('--max-condition', type=float, default=100.0)
    p.add_argument('configs', nargs='*', type=configuration,
                   default=[configuration(c) for c in DEFAULT_CONFIGS])
    args = p.parse_args()
    with tempfile.TemporaryDirectory(prefix='motion_tradeoff_') as folder:
        trade_off(args, *split_run(args.run, args.split, folder), folder)


def trade_off(args, fit_rows, judge_rows, folder):
    """Identify on fit_rows (unless given), then each configuration on judge_rows."""
    identified = args.identified
    if identified is None:
        identified = os.path.join(folder, 'identified.yaml')
        start = time.perf_counter()
        subprocess.run([sys.executable, '-m', 'torque_calib_ros', 'identify', '--urdf',
                        args.urdf, '--calibration', args.calibration, '--samples', fit_rows,
                        '--out', identified], check=True, stdout=subprocess.DEVNULL)
        print(f'identified on the first {args.split:.0%} of the rows in '
              f'{time.perf_counter() - start:.1f} s', file=sys.stderr)
    cal = read_calibration(identified)
    robot = Robot.from_file(args.urdf, gravity=cal.gravity, locked_joints=cal.locked_joints)
    estimator = WrenchEstimator(robot, cal)
    samples = read_samples(judge_rows, robot.joint_names, estimator.sensor_names, loads=False)
    print('| estimator | ee_wrench: 50 % delay, 10-90 % rise | phantom: RMS of the force '
          'norm (per axis) | ee_wrench_filtered: cutoff, 50 % delay, rise | phantom (per '
          'axis) |')
    print('| --- | --- | --- | --- | --- |')
    gains = []
    for kind, bandwidth, cutoff, differentiation in args.configs:
        settings = Settings()
        stream = replace(settings.stream, estimator=kind,
                         estimator_bandwidth=bandwidth or settings.stream.estimator_bandwidth)
        settings = replace(settings, stream=stream,
                           contact=replace(settings.contact, filter_cutoff=cutoff))
        pipeline = pipeline_of(estimator, cal, robot, differentiation, True, settings)
        table = replay_samples(pipeline, samples).table(filtered=True)
        interval, steps = pipeline.step_response(pipeline.steps.interval())
        good = table[:, 7] < args.max_condition
        raw, filtered = phantom(table[:, 1:4], good), phantom(table[:, 14:17], good)
        name = (f'{kind}, accelerations at {differentiation:g} Hz' if kind == INVERSE_DYNAMICS
                else f'{kind} at {bandwidth:g} Hz')
        a, b = steps['ee_wrench'], steps['ee_wrench_filtered']
        gains += [a.gain, b.gain]
        print(f'| {name} | {a.delay * 1e3:.1f} ms, {a.rise * 1e3:.1f} ms '
              f'| {raw[0]:.2f} N ({raw[1]:.2f}) | {cutoff:g} Hz, {b.delay * 1e3:.1f} ms, '
              f'{b.rise * 1e3:.1f} ms | {filtered[0]:.2f} N ({filtered[1]:.2f}) |', flush=True)
    motion = joint_motion_of(samples, 'full', DEFAULT_BANDWIDTH, SegmentRule.of(robot),
                             estimator.loads.has_inertia)
    offline = estimator.estimate_many(samples.positions, samples.readings,
                                      velocities=motion.velocities,
                                      accelerations=motion.accelerations)
    zero_phase = phantom(offline.wrench[:, :3], offline.condition < args.max_condition)
    print(f'\nzero phase (offline `estimate`, accelerations at {DEFAULT_BANDWIDTH:g} Hz forward '
          f'and backward): {zero_phase[0]:.2f} N ({zero_phase[1]:.2f})')
    # What no causal estimator can beat at a filter's delay: the offline estimate (it looks
    # ahead) through the same output filter.
    for cutoff in sorted({c[2] for c in args.configs}):
        low_pass = LowPass(cutoff, float('inf'))
        filtered = np.array([low_pass.update(t, w).copy()
                             for t, w in zip(samples.stamp, offline.wrench)])
        floor = phantom(filtered[:, :3], offline.condition < args.max_condition)
        print(f'zero phase through the {cutoff:g} Hz output filter: {floor[0]:.2f} N '
              f'({floor[1]:.2f})')
    print(f'\n{len(samples)} rows judged ({np.sum(good)} with condition under '
          f'{args.max_condition:g}); step tests at {1.0 / interval:.4g} Hz, every output '
          f'read the step within {100 * max(abs(g - 1.0) for g in gains):.3f} % in steady '
          'state', file=sys.stderr)


if __name__ == '__main__':
    main()
