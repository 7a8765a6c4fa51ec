#!/usr/bin/env python3
"""
Link identification on the bundled arm: a URDF with wrong inertials, calibrated three ways.

For each seed the truth arm (urdf/arm6.urdf, Table 1 sensors, mount tilted 20 deg) makes
calibration samples (100 poses x unloaded and 0.5 kg at both ends of the L-bar) and 200
validation pushes of 0-5 N. The fit gets (a) the true URDF, (b) a URDF with masses off
5-20 % and CoMs 5-20 mm and `--link-inertia urdf`, (c) the same URDF with the links
identified (the default). Printed: force RMS (per axis) on the pushes, the worst gain and
axis error over the sensors without axial sensitivity, and the goodness-of-fit verdict.

    python scripts/bench_link_inertia.py [--seeds 1 2 3 4 5] [--axial]
"""
import argparse
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from torque_calib_ros.core.calibration.fit import fit_calibration  # noqa: E402
from torque_calib_ros.core.estimation import estimation_many  # noqa: E402
from torque_calib_ros.core.estimation.estimation import WrenchEstimator  # noqa: E402
from torque_calib_ros.core.model.layout import load_layout  # noqa: E402
from torque_calib_ros.core.model.robot import Robot  # noqa: E402
from torque_calib_ros.core.sensor_model.actual_frame import (  # noqa: E402
                                                             actual_frame_from_compliance,
                                                             axial_sensitivity, axis_in_nominal)
from torque_calib_ros.sim import truth  # noqa: E402
from torque_calib_ros.sim.urdf_errors import perturb_inertials  # noqa: E402

GRAVITY = (0.0, -3.354072, -9.215237)
LOADS = [(0.0, (0.0, 0.0, 0.0))] + [(0.5, c) for c in truth.CALIBRATION_BAR]
AXIAL_FREE = 1e-3   # m: |kappa| below this counts as "without axial sensitivity"


def frame_errors(arm, cal):
    """Worst relative gain error and axis angle [deg] over sensors without axial terms."""
    gains, angles = [0.0], [0.0]
    for s, true in zip(cal.sensors, arm.sensors):
        if not s.identifiable or abs(axial_sensitivity(true.compliance)) > AXIAL_FREE:
            continue
        t = actual_frame_from_compliance(true.compliance)
        gains.append(abs(s.frame.gamma / t.gamma - 1.0))
        d_true, d = axis_in_nominal(t)[0], axis_in_nominal(s.frame)[0]
        angles.append(np.degrees(np.arccos(np.clip(d_true @ d, -1.0, 1.0))))
    return 100 * max(gains), max(angles)


def force_rms(robot, cal, positions, wrenches, readings):
    est = WrenchEstimator(robot, cal, frame='ee')
    errors = [est.estimate(q, z).wrench[:3] - w[:3]
              for q, z, w in zip(positions, readings, wrenches)]
    return estimation_many.force_rms(errors)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--seeds', type=int, nargs='+', default=[1, 2, 3, 4, 5])
    parser.add_argument('--axial', action='store_true',
                        help='random sensors with axial sensitivity on two of them instead '
                        'of Table 1')
    args = parser.parse_args()
    text = (ROOT / 'urdf' / 'arm6.urdf').read_text(encoding='utf-8')
    layout = load_layout(ROOT / 'config' / 'sensors.yaml')
    true_robot = Robot(text, GRAVITY)
    print('| seed | force RMS (per axis), true URDF [N] | wrong URDF, urdf [N] | '
          'wrong URDF, identify [N] | ratio | gain err % urdf / id | axis err deg urdf / id | '
          'residual/noise urdf / id |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- |')
    for seed in args.seeds:
        rng = np.random.default_rng(seed)
        sensors = (truth.table1_sensors() if not args.axial else
                   [truth.random_sensor(rng, axial=0.03 if k in (2, 5) else 0.0)
                    for k in range(len(layout.sensors))])
        arm = truth.TruthArm(true_robot, true_robot.resolve_sensors(layout), sensors)
        samples = truth.calibration_samples(
            arm, truth.random_positions(true_robot, 100, rng), LOADS, rng)
        positions = truth.random_positions(true_robot, 200, rng)
        wrenches = truth.random_wrenches(200, rng, max_force=5.0)
        readings = np.array([arm.readings(q, wrench_ee=w, rng=rng)
                             for q, w in zip(positions, wrenches)])
        wrong = Robot(perturb_inertials(text, rng), GRAVITY)
        rows = []
        for robot, mode in ((true_robot, 'urdf'), (wrong, 'urdf'), (wrong, 'identify')):
            cal = fit_calibration(robot, layout, samples, link_inertia=mode)
            fitness = cal.goodness_of_fit
            verdict = f'{fitness["ratio"]:.3g}x {"mismatch" if fitness["mismatch"] else "ok"}'
            rows.append((force_rms(robot, cal, positions, wrenches, readings),
                         *frame_errors(arm, cal), verdict))
        print(f'| {seed} | {rows[0][0]:.4f} | {rows[1][0]:.4f} | {rows[2][0]:.4f} | '
              f'{rows[2][0] / rows[0][0]:.2f} | {rows[1][1]:.2f} / {rows[2][1]:.2f} | '
              f'{rows[1][2]:.2f} / {rows[2][2]:.3f} | {rows[1][3]} / {rows[2][3]} |')


if __name__ == '__main__':
    main()
