"""
Each usable sensor's row of A F = y under an estimator's model: e_i, bias, scale, noise.

Row i of the system is e_i X_i F with e_i the sensor's row on its load L_i, and its
right-hand side the gauge reading in the row's units, (z_i - b_i) * scale_i. One
definition of that reading (gauge_part) and one compiled kernel of the rows (sample_rows)
serve the per-sample system (system_one) and the batch one (rows_many).
"""
from dataclasses import dataclass

import numpy as np

from torque_calib_ros.core.compiled import kernel
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.load_kernel import cross, loads_one, times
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


@kernel
def sample_rows(rows, sensor_rot, sensor_pos, ee_pos, link, inertial, z, a, y, dynamic):
    """
    Write one sample's A F = y into a (m, 6), y (m,) and the motion's part `dynamic` (m,).

    Row i is e_i X_i F with e_i the sensor's row (C_i, or the actual frame's unit row) on
    its load L_i in its nominal frame, F at the ee in base axes (moment about the ee
    origin): written out, e_i's force and moment parts turned into base axes, the moment
    part's lever from the sensor to the ee. y_i is the reading z_i (gauge_part) less
    e_i . L_i of the links (link, base axes about the sensor origin). dynamic_i: the part
    of y_i the links' motion takes out (inertial).
    """
    for i in range(len(rows)):
        r = sensor_rot[i]
        force_row = times(r, rows[i, :3])
        moment_row = times(r, rows[i, 3:])
        lever = (ee_pos[0] - sensor_pos[i, 0], ee_pos[1] - sensor_pos[i, 1],
                 ee_pos[2] - sensor_pos[i, 2])
        # m_i = m_E + (p_E - p_i) x f: the moment row meets the force as moment_row x lever.
        turn = cross(moment_row, lever)
        a[i, 0] = force_row[0] + turn[0]
        a[i, 1] = force_row[1] + turn[1]
        a[i, 2] = force_row[2] + turn[2]
        a[i, 3], a[i, 4], a[i, 5] = moment_row
        links, moving = 0.0, 0.0
        for c in range(3):
            links += force_row[c] * link[i, c] + moment_row[c] * link[i, 3 + c]
            moving += force_row[c] * inertial[i, c] + moment_row[c] * inertial[i, 3 + c]
        y[i] = z[i] - links
        dynamic[i] = -moving


@kernel
def rows_many(rows, sensor_rot, sensor_pos, ee_pos, link, inertial, z, a, y, dynamic):
    """sample_rows of N samples (a leading sample axis on every argument but rows)."""
    for k in range(len(z)):
        sample_rows(rows, sensor_rot[k], sensor_pos[k], ee_pos[k], link[k], inertial[k], z[k],
                    a[k], y[k], dynamic[k])


@kernel
def system_one(floats, ints, link_gravity, rows, z, q, v, qdd, moving):
    """
    One sample's A F = y from its joint motion: -> (a (m, 6), y, dynamic, ee (7, 3)).

    The kinematics and loads of a JointChain's floats and ints (load_kernel.loads_one),
    then sample_rows; ee: the ee's rotation (3 rows), position and motion (3 rows).
    """
    sensor_rot, sensor_pos, ee_rot, ee_pos, link, inertial, ee_motion, _, _ = loads_one(
        floats, ints, link_gravity, q, v, qdd, moving)
    m = len(rows)
    a, y, dynamic = np.empty((m, 6)), np.empty(m), np.empty(m)
    sample_rows(rows, sensor_rot, sensor_pos, ee_pos, link, inertial, z, a, y, dynamic)
    ee = np.empty((7, 3))
    ee[:3] = ee_rot
    ee[3] = ee_pos
    ee[4:] = ee_motion
    return a, y, dynamic, ee
