"""
The calibration report: one PNG that shows at a glance whether a calibration is any good.

Panels: each sensor's residual against the sample index and against the load, crosstalk in
the nominal frame versus what is left in the actual sensing frame, predicted versus measured
gauge output, and with validation samples the estimated versus true force per axis (like
the paper's Fig. 10) with the RMS error. Residuals and readings are divided by gamma, so
every sensor is in N m about its sensing axis and all share one scale.

matplotlib (Agg, headless) is imported only inside render_report: a node that may write a
report does not pay for it at start, and the numbers (report_data) need numpy only.
"""
from dataclasses import dataclass
from io import BytesIO
import os
from typing import Optional

import numpy as np

from torque_calib_ros.core.calibration.fit import theoretical_loads
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.files.atomic import write_atomic
from torque_calib_ros.core.model.robot import LoadModel
from torque_calib_ros.core.sensor_model.actual_frame import (compliance_from_actual_frame,
                                                             compliance_in_actual_frame)
from torque_calib_ros.core.sensor_model.compliance import crosstalk_percent

DPI = 110


@dataclass
class SensorReport:
    name: str
    identifiable: bool
    reason: Optional[str]
    measured: Optional[np.ndarray] = None    # (z - bias) / gamma [N m]
    predicted: Optional[np.ndarray] = None   # model's (z - bias) / gamma [N m]
    crosstalk_nominal: Optional[float] = None   # Table 1 ratio [%]
    crosstalk_actual: Optional[float] = None    # the same ratio in the actual frame [%]
    summary: str = ''                        # gamma, tilt, offset with their 1 sigma

    @property
    def residual(self):
        return self.measured - self.predicted


@dataclass
class ReportData:
    model: str
    sensors: list
    load_label: list        # per sample: 'unloaded' or '0.5 kg @ [x, y, z]'
    validation: Optional[tuple] = None   # (estimated (M, 6), true (M, 6)) in ee axes


def model_compliance(sensor, model):
    """Return the (C, bias) the chosen model predicts a reading with."""
    if model == 'compliance':
        return sensor.compliance, sensor.bias
    return compliance_from_actual_frame(sensor.frame), sensor.bias_actual_frame


def load_labels(samples):
    return ['unloaded' if m == 0 else f'{m:g} kg @ {np.round(c, 3).tolist()}'
            for m, c in zip(samples.load_kg, samples.load_com)]


def report_data(robot, cal, samples, validation=None):
    """Compute the numbers behind the report; validation = (Samples, true ee wrenches)."""
    loads = theoretical_loads(LoadModel(robot, cal.layout_of(), cal.link_gravity,
                                        cal.link_inertials), samples)
    sensors = []
    for k, s in enumerate(cal.sensors):
        if not s.identifiable:
            sensors.append(SensorReport(s.spec.name, False, s.reason))
            continue
        c, bias = model_compliance(s, cal.model)
        gamma = s.frame.gamma
        sensors.append(SensorReport(
            s.spec.name, True, None, measured=(samples.readings[:, k] - bias) / gamma,
            predicted=loads[:, k] @ c / gamma, crosstalk_nominal=crosstalk_percent(s.compliance),
            crosstalk_actual=crosstalk_percent(compliance_in_actual_frame(c, s.frame)),
            summary=_summary(s)))
    checked = None
    if validation is not None:
        val_samples, truth = validation
        estimator = WrenchEstimator(robot, cal, model=cal.model, frame='ee')
        estimated = np.array([estimator.estimate(q, z).wrench for q, z in
                              zip(val_samples.positions, val_samples.readings)])
        checked = (estimated, np.asarray(truth, dtype=float))
    return ReportData(cal.model, sensors, load_labels(samples), checked)


def _summary(s):
    f, std = s.frame, s.frame_std if s.frame_std is not None else np.full(5, np.nan)
    return (f'{s.spec.name:<14} gamma {f.gamma:8.1f} +-{100 * std[0] / f.gamma:.2g}%  '
            f'tilt {np.degrees(f.alpha_x):6.1f} {np.degrees(f.alpha_y):6.1f} '
            f'+-{np.degrees(max(std[1:3])):.2g} deg  offset {1e3 * f.l_x:5.1f} '
            f'{1e3 * f.l_y:5.1f} +-{1e3 * max(std[3:5]):.2g} mm')


def _summary_panel(ax, data):
    lines = [s.summary if s.identifiable else f'{s.name:<15} NOT identifiable'
             for s in data.sensors]
    ax.axis('off')
    ax.text(-0.1, 1.0, 'actual sensing frames (+- 1 sigma)\n\n' + '\n'.join(lines),
            family='monospace', fontsize=5.8, va='top', ha='left', transform=ax.transAxes)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def _residual_panels(fig, grid, data, used):
    index_ax = fig.add_subplot(grid[0, :2])
    load_ax = fig.add_subplot(grid[0, 2], sharey=index_ax)
    groups = list(dict.fromkeys(data.load_label))
    colours = [f'C{k % 10}' for k in range(len(groups))]
    spacing = 6 * max(max(_rms(s.residual) for s in used), 1e-12)
    for row, s in enumerate(used):
        offset = -row * spacing
        for g, (group, colour) in enumerate(zip(groups, colours)):
            mask = np.array([label == group for label in data.load_label])
            x = np.flatnonzero(mask)
            index_ax.plot(x, s.residual[mask] + offset, '.', ms=3, color=colour,
                          label=group if row == 0 else None)
            jitter = g + 0.25 * np.sin(1.7 * np.arange(len(x)))
            load_ax.plot(jitter, s.residual[mask] + offset, '.', ms=3, color=colour)
        index_ax.axhline(offset, color='0.8', lw=0.6, zorder=0)
        load_ax.axhline(offset, color='0.8', lw=0.6, zorder=0)
    index_ax.set_yticks([-r * spacing for r in range(len(used))])
    index_ax.set_yticklabels([f'{s.name}\nrms {1e3 * _rms(s.residual):.2f} mN m' for s in used],
                             fontsize=7)
    index_ax.set_xlabel('sample index')
    index_ax.set_title(f'residual per sensor (measured - model {data.model}), N m about the '
                       f'sensing axis; one grid step = {spacing:.2g} N m', fontsize=9)
    index_ax.legend(fontsize=7, loc='upper right', ncol=len(groups))
    load_ax.set_xticks(range(len(groups)))
    load_ax.set_xticklabels([g.replace(' @ ', '\n@ ') for g in groups], fontsize=7)
    load_ax.tick_params(labelleft=False)
    load_ax.set_title('residual against the load', fontsize=9)


def _crosstalk_panel(ax, used):
    x = np.arange(len(used))
    ax.bar(x - 0.2, [s.crosstalk_nominal for s in used], 0.4, label='nominal frame')
    ax.bar(x + 0.2, [s.crosstalk_actual for s in used], 0.4, label='actual frame (after)')
    for k, s in enumerate(used):
        ax.annotate(f'{s.crosstalk_actual:.1f}', (k + 0.2, s.crosstalk_actual), fontsize=6,
                    ha='center', va='bottom')
    ax.set_xticks(x)
    ax.set_xticklabels([s.name for s in used], rotation=45, ha='right', fontsize=7)
    ax.set_ylabel('crosstalk [%]')
    ax.set_title('crosstalk max|C other| / |Ctz|: nominal vs after calibration', fontsize=9)
    ax.legend(fontsize=7)


def _prediction_panel(ax, used):
    for k, s in enumerate(used):
        ax.plot(s.predicted, s.measured, '.', ms=3, color=f'C{k % 10}', label=s.name)
    low = min(min(s.predicted.min(), s.measured.min()) for s in used)
    high = max(max(s.predicted.max(), s.measured.max()) for s in used)
    ax.plot([low, high], [low, high], 'k-', lw=0.6)
    ax.set_xlabel('predicted [N m]')
    ax.set_ylabel('measured [N m]')
    ax.set_title('gauge output (minus bias) / gamma: predicted vs measured', fontsize=9)
    ax.legend(fontsize=6, ncol=2)


def _validation_panels(fig, grid, validation):
    estimated, truth = validation
    error = estimated[:, :3] - truth[:, :3]
    for k, axis in enumerate('xyz'):
        ax = fig.add_subplot(grid[2, k])
        ax.plot(truth[:, k], estimated[:, k], '.', ms=3)
        low, high = truth[:, k].min(), truth[:, k].max()
        ax.plot([low, high], [low, high], 'k-', lw=0.6)
        ax.set_xlabel(f'true F{axis} [N]')
        ax.set_ylabel(f'estimated F{axis} [N]')
        ax.set_title(f'F{axis} (ee axes): RMS error {force_rms(error[:, k]):.4f} N',
                     fontsize=9)
    return force_rms(error)


def render_report(path, data, title):
    """Draw the report and write the PNG atomically; -> the force RMS (per axis) or None."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.figure import Figure
    used = [s for s in data.sensors if s.identifiable]
    rows = 3 if data.validation is not None else 2
    fig = Figure(figsize=(15, 4.6 * rows), dpi=DPI)
    grid = fig.add_gridspec(rows, 3, hspace=0.45, wspace=0.3, top=1.0 - 0.35 / rows)
    missing = [s for s in data.sensors if not s.identifiable]
    heading = title + (''.join(f'\nNOT identifiable {s.name}: {s.reason}' for s in missing))
    force_rms = None
    if used:
        _residual_panels(fig, grid, data, used)
        _crosstalk_panel(fig.add_subplot(grid[1, 0]), used)
        _prediction_panel(fig.add_subplot(grid[1, 1]), used)
        _summary_panel(fig.add_subplot(grid[1, 2]), data)
        if data.validation is not None:
            force_rms = _validation_panels(fig, grid, data.validation)
            heading += f'\nvalidation force RMS (per axis) error {force_rms:.4f} N'
    fig.suptitle(heading, fontsize=10, ha='left', x=0.02)
    buffer = BytesIO()
    fig.savefig(buffer, format='png')
    write_atomic(path, buffer.getvalue())
    return force_rms


def write_report(path, robot, cal, samples, validation=None):
    """Build and write the report; returns the validation force RMS (per axis) or None."""
    data = report_data(robot, cal, samples, validation)
    used = sum(s.identifiable for s in cal.sensors)
    title = (f'{os.path.basename(path)}: calibration of {cal.created}, model {cal.model}, '
             f'{len(samples)} samples, {used}/{len(cal.sensors)} sensors identifiable')
    return render_report(path, data, title)


def report_path(calibration_path):
    """Where the report of a calibration goes: beside it, <name>.report.png."""
    root, ext = os.path.splitext(os.fspath(calibration_path))
    return (root if ext in ('.yaml', '.yml') else root + ext) + '.report.png'
