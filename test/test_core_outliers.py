"""Outlier-proof calibration: 16 bad samples of 400 against known truth."""
import io

from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY, TWO_POINT_LOADS
import numpy as np
import pytest

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.calibration.outliers import find_outliers
from torque_calib_ros.core.calibration.progress import summary
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.sim import truth
from torque_calib_ros.tools.commands.fit import print_fit_table

POSES = 134   # x 3 loads = 402 samples
BAD = 16


@pytest.fixture(scope='module')
def case():
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    layout = load_layout(SENSORS)
    rng = np.random.default_rng(3)
    arm = truth.TruthArm(robot, layout, truth.table1_sensors(0.005, rng))
    clean = truth.calibration_samples(arm, truth.random_positions(robot, POSES, rng),
                                      TWO_POINT_LOADS, rng)
    clean = clean.subset(np.arange(400))
    bad = clean.subset(np.arange(400))
    index = rng.choice(400, BAD, replace=False)
    for n, j in enumerate(index):
        q = bad.positions[j]
        if n < 6:
            # The weight forgotten on the record: hanging, but the record says unloaded
            # (or the other way round).
            hanging = 0.5 if bad.load_kg[j] == 0 else 0.0
            bad.readings[j] = arm.readings(q, load_kg=hanging, load_com=(0.1, 0.0, 0.03),
                                           rng=rng)
        elif n < 11:
            # Bumped while the sample averaged: a push of 2-5 N on the tool.
            push = truth.random_wrenches(1, rng, max_force=5.0)[0]
            push[:3] *= 2.0 / max(np.linalg.norm(push[:3]), 1e-9) + 0.6
            bad.readings[j] = arm.readings(q, wrench_ee=push, load_kg=bad.load_kg[j],
                                           load_com=bad.load_com[j], rng=rng)
        else:
            # One gauge glitched (a connector knocked): 100 noise sigmas on one sensor.
            k = int(rng.integers(8))
            bad.readings[j, k] += 100.0 * arm.noise[k]
    positions = truth.random_positions(robot, 300, rng)
    wrenches = truth.random_wrenches(300, rng)
    validation = [arm.measure(q, wrench_ee=w, rng=rng) for q, w in zip(positions, wrenches)]
    return robot, layout, clean, bad, {int(j) for j in index}, positions, validation


def force_error(robot, cal, positions, validation):
    est = WrenchEstimator(robot, cal, model='compliance')
    errors = [est.estimate(q, z).wrench[:3] - truth_w[:3]
              for q, (z, truth_w) in zip(positions, validation)]
    return force_rms(errors)


def test_sixteen_bad_of_four_hundred(case):
    robot, layout, clean, bad, index, positions, validation = case
    cal_clean = fit_calibration(robot, layout, clean)
    cal_naive = fit_calibration(robot, layout, bad, exclude_outliers=False)
    cal = fit_calibration(robot, layout, bad)
    named = {e['row'] - 2 for e in cal.excluded_samples}
    err_clean = force_error(robot, cal_clean, positions, validation)
    err_naive = force_error(robot, cal_naive, positions, validation)
    err = force_error(robot, cal, positions, validation)
    print(f'clean {err_clean:.4f} N, 16 bad kept {err_naive:.4f} N, excluded {err:.4f} N; '
          f'named {len(named & index)} of 16, good excluded {len(named - index)}')
    assert err_naive > 2.0 * err_clean   # the bad samples matter
    assert len(named & index) >= 13
    assert len(named - index) <= 8
    assert err < 1.25 * err_clean
    assert cal.samples == 400 - len(named)


def test_excluded_samples_round_trip_through_the_yaml(case, tmp_path):
    robot, layout, _, bad, _, _, _ = case
    cal = fit_calibration(robot, layout, bad)
    write_calibration(tmp_path / 'c.yaml', cal)
    back = read_calibration(tmp_path / 'c.yaml')
    assert back.excluded_samples == cal.excluded_samples
    assert all(e['reason'] for e in back.excluded_samples)


def test_clean_data_loses_almost_nothing(case):
    robot, layout, clean, _, _, _, _ = case
    cal = fit_calibration(robot, layout, clean)
    assert len(cal.excluded_samples) <= 2


def test_more_than_the_fraction_is_refused_with_the_rows(case):
    robot, layout, clean, _, _, _, _ = case
    loads_wrong = clean.subset(np.arange(100))
    loads_wrong.load_kg[:20] = np.where(loads_wrong.load_kg[:20] > 0, 0.0, 0.5)
    loads_wrong.load_com[:20] = (0.1, 0.0, 0.03)
    with pytest.raises(InputError, match=r'samples look like outliers \(rows 2, 3, '):
        fit_calibration(robot, layout, loads_wrong)


def test_a_constant_sensor_does_not_make_outliers():
    rng = np.random.default_rng(0)
    loads = rng.normal(size=(50, 2, 6))
    readings = np.stack([loads[:, 0] @ np.arange(1.0, 7.0) + rng.normal(0, 0.01, 50),
                         np.full(50, 3.0)], axis=1)
    assert find_outliers(loads, readings) == []


def test_fit_table_and_compute_summary_list_the_excluded_rows(case):
    robot, layout, _, bad, _, _, _ = case
    cal = fit_calibration(robot, layout, bad)
    out = io.StringIO()
    print_fit_table(cal, out)
    first = cal.excluded_samples[0]
    line = f'excluded sample row {first["row"]}: {first["reason"]}'
    assert line in out.getvalue()
    assert line in summary(cal, 'c.yaml')
