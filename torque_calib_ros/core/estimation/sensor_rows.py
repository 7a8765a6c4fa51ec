"""
Each usable sensor's row of A F = y under an estimator's model: e_i, bias, scale, noise.

Row i of the system is e_i X_i F with e_i the sensor's row on its load L_i, and its
right-hand side the gauge reading in the row's units, (z_i - b_i) * scale_i. One
definition of that reading serves the per-sample system and the batch one (gauge_part).
"""
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.sensor_model.actual_frame import sensing_row


@dataclass
class SensorRows:
    """The rows of the usable sensors `used` (core.calibration sensors) under `model`."""

    rows: np.ndarray         # (m, 6) e_i
    bias: np.ndarray         # (m,) gauge units
    scale: object            # (m,) or 1.0: gauge units -> the row's units
    sigma: np.ndarray        # (m,) noise of each row, in the row's units
    gauge_noise: np.ndarray  # (m,) noise in gauge units whatever the model
    gamma: np.ndarray = None  # (m,) actual_frame only

    @classmethod
    def of(cls, model, used):
        """Set up the rows of `model` ('actual_frame', 'compliance' or 'nominal')."""
        # Gauge units whatever the model: what the fault monitor's per-gauge checks compare to.
        gauge_noise = np.array([s.residual_rms for s in used])
        if model == 'actual_frame':
            # tau' = (z - b) / gamma is the torque about the actual axis: e . L_i with the
            # actual frame's row e (its J' column, eq. 22, once mapped to the ee).
            gamma = np.array([s.frame.gamma for s in used])
            rows = cls(np.stack([sensing_row(s.frame) for s in used]),
                       np.array([s.bias_actual_frame for s in used]), 1.0 / gamma,
                       np.array([s.residual_rms_actual_frame for s in used]) / gamma,
                       gauge_noise, gamma)
        else:
            rows = cls(np.stack([s.compliance for s in used]), np.array([s.bias for s in used]),
                       1.0, gauge_noise.copy(), gauge_noise)
            if model == 'nominal':
                rows.rows[:, :5] = 0.0
        if not np.all(rows.sigma > 0):
            raise InputError('every sensor needs a positive residual_rms (its noise level)')
        return rows


def gauge_part(readings, usable_index, bias, scale, friction=None):
    """
    Return the readings (..., sensors) of the usable sensors in their rows' units.

    friction (..., m) [gauge units], an identification's joint friction, is taken out too.
    """
    z = readings[..., usable_index] - bias
    return (z if friction is None else z - friction) * scale
