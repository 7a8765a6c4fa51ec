"""
How far a calibration session has got: the sensors its samples already identify, in words.

The calibrate node logs this after every sample; `summary` is its answer to ~/compute.
"""
import math

import numpy as np

from torque_calib_ros.core.calibration.fit import fit_sensor, MIN_SAMPLES

MM = 1e3   # per m


class CalibrationProgress:
    """The theoretical loads of the samples so far, to tell which sensors they identify."""

    def __init__(self, robot, loads):
        self.robot = robot
        self.loads = loads
        self._sample_loads = []

    def __len__(self):
        return len(self._sample_loads)

    def add(self, load_kg, load_com, positions):
        self._sample_loads.append(self.loads.theoretical_loads(
            self.robot.configuration(positions), load_kg, load_com))

    def clear(self):
        self._sample_loads = []

    def reload(self, rows):
        """Start over from journal rows (stamp, load_kg, load_com, positions, readings)."""
        self.clear()
        for _, load_kg, load_com, positions, _ in rows:
            self.add(load_kg, load_com, positions)

    def text(self, readings):
        """Say which sensors the samples identify: 'identifiable 6/8 sensors (not yet: s1, s6)'."""
        specs = self.loads.layout.sensors
        count = len(self._sample_loads)
        if count < MIN_SAMPLES:
            return f'identifiable 0/{len(specs)} sensors (a fit needs {MIN_SAMPLES} samples)'
        loads = np.stack(self._sample_loads)
        missing = [spec.name for k, spec in enumerate(specs)
                   if not fit_sensor(spec, loads[:, k], readings[:, k]).identifiable]
        text = f'identifiable {len(specs) - len(missing)}/{len(specs)} sensors'
        return text + (f' (not yet: {", ".join(missing)})' if missing else '')


def summary(cal, path):
    """Describe what ~/compute wrote: samples, model, each sensor's frame or why it has none."""
    held_out = ', '.join(f'{m} {v:.3f} N' for m, v in cal.held_out_force_rms.items())
    lines = [f'calibration written to {path}: {cal.samples} samples, model {cal.model} '
             f'(held-out force RMS (per axis): {held_out or "n/a"})']
    for s in cal.sensors:
        if not s.identifiable:
            lines.append(f'{s.spec.name}: NOT identifiable: {s.reason}')
            continue
        f = s.frame
        lines.append(f'{s.spec.name}: gamma {f.gamma:.4g}, axis tilt '
                     f'({math.degrees(f.alpha_x):.2f}, {math.degrees(f.alpha_y):.2f}) deg, '
                     f'offset ({MM * f.l_x:.1f}, {MM * f.l_y:.1f}) mm, '
                     f'crosstalk {s.crosstalk_percent:.0f} %, '
                     f'residual {s.residual_rms:.3g}')
    if cal.link_inertia is not None:
        lines.append(f'link inertials: {cal.link_inertia.note}')
        lines += [f'  not determined by the data: {w.text()}' for w in cal.link_inertia.weak]
    if cal.goodness_of_fit:
        warning = 'WARNING: ' if cal.goodness_of_fit['mismatch'] else ''
        lines.append(warning + cal.goodness_of_fit['summary'])
    lines += [f'excluded sample row {e["row"]}: {e["reason"]}' for e in cal.excluded_samples]
    return '\n'.join(lines)
