"""
A nominal calibration: every gauge reads exactly sign times the torque about its nominal axis.

For drivers whose joint torques are already calibrated (a Franka's tau_J, factory-calibrated
joint torque sensors): no crosstalk, no fit, the gauge in N m. Per sensor the compliance is
[0, 0, 0, 0, 0, sign], the bias 0, the actual frame gamma 1 and alpha_x 0 (pi for sign -1:
a reversed gauge, core.sensor_model.actual_frame), the noise the given torque noise; the
links' weight from the URDF. `estimate` and the estimator node use it as any calibration.
"""
import dataclasses

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.sensor_model.actual_frame import actual_frame_from_compliance
from torque_calib_ros.core.sensor_model.calibration import (Calibration, LinkInertia,
                                                            SensorCalibration)
from torque_calib_ros.core.sensor_model.compliance import crosstalk_percent

# One sigma of a joint torque reading [N m] when the user gives none: about a Franka
# tau_J's at rest. It weighs the sensors against each other (all alike here) and sets the
# fault monitor's and the covariance's scale, not the wrench itself.
DEFAULT_NOISE = 0.01
# The full-compliance regressor's rank a fit would have: 6 coefficients and the bias.
_FULL_RANK = 7
NOTE = 'nominal: gauge = sign x torque about the nominal z axis [N m], no fit'


def nominal_compliance(sign):
    """Return C = [0, 0, 0, 0, 0, sign]: the gauge is sign times the torque about z."""
    return np.array([0.0, 0.0, 0.0, 0.0, 0.0, float(sign)])


def nominal_calibration(robot, layout, noise=DEFAULT_NOISE):
    """
    Return the nominal Calibration of `layout` (core.model.layout) on `robot`.

    The robot (core.model.robot.Robot, its gravity and locked joints as the layout's)
    resolves the sensors' nominal frames and gives the fingerprint and base frame.
    """
    if not (np.isfinite(noise) and noise > 0):
        raise InputError(f'noise must be a positive torque [N m], got {noise!r}')
    resolved = robot.resolve_sensors(layout)
    sensors = []
    for given, spec in zip(layout.sensors, resolved.sensors):
        # The resolved spec carries the layout's sign whatever the resolver kept.
        spec = dataclasses.replace(spec, sign=given.sign)
        compliance = nominal_compliance(spec.sign)
        frame = actual_frame_from_compliance(compliance)
        # -0.0 folded into 0: the file reads the same for either sign.
        frame = dataclasses.replace(frame, alpha_y=frame.alpha_y + 0.0,
                                    l_x=frame.l_x + 0.0, l_y=frame.l_y + 0.0)
        sensors.append(SensorCalibration(
            spec=spec, identifiable=True, reason=None, residual_rms=float(noise),
            rank=_FULL_RANK, compliance=compliance, bias=0.0,
            crosstalk_percent=float(crosstalk_percent(compliance)), frame=frame,
            axial_sensitivity=0.0, residual_rms_actual_frame=float(noise), note=NOTE,
            bias_actual_frame=0.0))
    return Calibration(
        model='compliance', robot_fingerprint=robot.fingerprint, base_frame=robot.base_frame,
        ee_frame=layout.ee_frame, gravity=np.array(robot.gravity, dtype=float),
        link_gravity=True, samples=0, sensors=sensors,
        link_inertia=LinkInertia(source='urdf', note='nominal calibration: the URDF inertials'),
        locked_joints=dict(layout.locked_joints))
