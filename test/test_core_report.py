"""The report: its numbers against an oracle, and a PNG that is written and looked at."""
from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.calibration.report import (render_report, report_data, report_path,
                                                      write_report)
from torque_calib_ros.core.files.samples import Samples
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.sensor_model.actual_frame import (ActualFrame,
                                                             compliance_from_actual_frame,
                                                             compliance_in_actual_frame)
from torque_calib_ros.sim import truth

LOADS = [(0.0, (0.0, 0.0, 0.0)), (0.5, (0.1, 0.0, 0.03)), (0.5, (0.0, 0.1, 0.03))]


@pytest.fixture(scope='module')
def calibrated():
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    layout = robot.resolve_sensors(load_layout(SENSORS))
    arm = truth.TruthArm(robot, layout, truth.table1_sensors(0.005))
    rng = np.random.default_rng(3)
    samples = truth.calibration_samples(arm, truth.random_positions(robot, 100, rng), LOADS, rng)
    cal = fit_calibration(robot, layout, samples)
    positions = truth.random_positions(robot, 60, rng)
    pushes = truth.random_wrenches(60, rng, max_force=5.0)
    readings = np.array([arm.readings(q, wrench_ee=w, rng=rng) for q, w in zip(positions,
                                                                               pushes)])
    validation = (Samples(np.arange(60.0), np.zeros(60), np.zeros((60, 3)), positions,
                          readings), pushes)
    return robot, arm, cal, samples, validation


def test_compliance_in_the_actual_frame_leaves_only_what_the_frame_cannot_explain():
    frame = ActualFrame(500.0, 0.1, -0.2, 0.02, -0.01)
    c = compliance_from_actual_frame(frame)
    expected = [0, 0, 0, 0, 0, 500.0]
    assert compliance_in_actual_frame(c, frame) == pytest.approx(expected, abs=1e-9)
    kappa = 0.05   # m: an axial force sensitivity stays, as Cfz' = gamma kappa
    r3 = c[3:] / 500.0
    with_axial = c + np.concatenate([500.0 * kappa * r3, np.zeros(3)])
    assert compliance_in_actual_frame(with_axial, frame) == pytest.approx(
        [0, 0, 500.0 * kappa, 0, 0, 500.0], abs=1e-9)


def test_report_numbers(calibrated):
    robot, arm, cal, samples, validation = calibrated
    data = report_data(robot, cal, samples, validation)
    assert cal.model == 'compliance'
    for s, sensor, true in zip(data.sensors, cal.sensors, arm.sensors):
        # Residual in N m about the axis: the fit's residual RMS over gamma.
        rms = np.sqrt(np.mean(s.residual**2))
        assert rms == pytest.approx(sensor.residual_rms / sensor.frame.gamma, rel=1e-6)
        assert rms == pytest.approx(0.005, rel=0.3)         # the simulated noise, 0.005 N m
        assert s.crosstalk_nominal == pytest.approx(sensor.crosstalk_percent)
        # What stays in the actual frame is the axial sensitivity (Table 1's sensor 6).
        assert s.crosstalk_actual == pytest.approx(100 * abs(sensor.axial_sensitivity),
                                                   rel=0.02, abs=0.2)
    estimated, true = data.validation
    error = np.sqrt(np.mean((estimated[:, :3] - true[:, :3])**2))
    assert error < 0.1                                          # N, on pushes of 0-5 N


def test_report_png_is_written_beside_the_calibration(calibrated, tmp_path):
    robot, _, cal, samples, validation = calibrated
    path = report_path(tmp_path / 'arm.yaml')
    assert path == str(tmp_path / 'arm.report.png')
    force_rms = write_report(path, robot, cal, samples, validation)
    assert 0.0 < force_rms < 0.1
    with open(path, 'rb') as f:
        head = f.read(24)
    assert head[:8] == b'\x89PNG\r\n\x1a\n'
    width, height = int.from_bytes(head[16:20], 'big'), int.from_bytes(head[20:24], 'big')
    assert (width, height) == (1650, 1518)   # 15 x 13.8 in at 110 dpi: three rows of panels


def test_report_of_a_calibration_with_unidentifiable_sensors(calibrated, tmp_path):
    robot, _, cal, samples, _ = calibrated
    cal.sensors[0].identifiable, cal.sensors[0].reason = False, 'never sees torque'
    try:
        data = report_data(robot, cal, samples)
        assert data.sensors[0].measured is None and data.validation is None
        assert render_report(tmp_path / 'r.png', data, 'title') is None
    finally:
        cal.sensors[0].identifiable, cal.sensors[0].reason = True, None
