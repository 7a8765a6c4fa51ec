"""
The gauges' readings of a moving arm, linear in what identification estimates.

With nothing touching the tool, a usable sensor's reading in its row's units (the
estimator's y_i = (z_i - b_i) s_i, core/estimation/sensor_rows.py) is

    y_i = -(W^T Y(q, v, a))_i pi + s_i (o_i + v_i w_j + c_i tanh(w_j / w_c))

where Y is Pinocchio's joint-torque regressor of the estimator's probe model (its probe
joints' "torques" are the full wrench each sensor's joint transmits, core/model/robot.py),
W maps those wrenches onto the sensors' rows (LoadModel.sensor_rows) and pi stacks the
moving bodies' dynamic parameters (Pinocchio's order, each in its joint's frame). The same
W and Y give the estimator's e_i L_i,links: test_identification checks Y pi against the
estimator's load model to 1e-10.
"""
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from torque_calib_ros.core.estimation.sensor_rows import gauge_part
from torque_calib_ros.core.sensor_model.dynamics_model import coulomb, FRICTION_VELOCITY

PARAMETERS = 10


@dataclass
class Columns:
    """Where each unknown sits in a regressor row."""

    bodies: list        # original joint ids of the moving bodies the sensors see
    offsets: slice
    viscous: slice
    coulomb: slice
    friction_sensors: np.ndarray   # usable sensors with a joint (their friction columns)

    @property
    def inertial(self):
        return slice(0, PARAMETERS * len(self.bodies))


class ReadingRegressor:
    """The rows of y = A x for an estimator's usable sensors, x = [pi; o; v; c]."""

    def __init__(self, estimator):
        self.estimator = estimator
        loads = estimator.loads
        model, probe = loads.model, loads.probe
        self._data = probe.createData()
        sensor_joints = set(loads.sensor_joint)
        # A body counts when some sensor carries it: its joint is distal to a sensor's.
        bodies = [j for j in range(1, model.njoints)
                  if sensor_joints & set(model.supports[j])]
        # The probe model carries body j on j's probe when it has one, else on j itself.
        self._probe_body = []
        for j in bodies:
            name = model.names[j]
            probed = probe.existJointName(f'{name}/probe')
            self._probe_body.append(probe.getJointId(f'{name}/probe' if probed else name))
        names = estimator.robot.joint_names
        used = loads.layout.sensors          # the usable sensors, in the estimator's order
        with_joint = [k for k, s in enumerate(used) if s.joint in names]
        self.friction_joint = np.array([names.index(used[k].joint) for k in with_joint],
                                       dtype=int)
        m, n_body = len(used), PARAMETERS * len(bodies)
        f = len(with_joint)
        self.columns = Columns(bodies, slice(n_body, n_body + m),
                               slice(n_body + m, n_body + m + f),
                               slice(n_body + m + f, n_body + m + 2 * f),
                               np.array(with_joint, dtype=int))
        self.size = n_body + m + 2 * f
        self._friction = np.arange(f)
        # gauge units -> the rows' units, per sensor (1.0 broadcast for compliance rows)
        self._scale = np.broadcast_to(np.asarray(estimator.scale, dtype=float), (m,))
        self._scale_f = self._scale[self.columns.friction_sensors]
        self.urdf = np.concatenate([model.inertias[j].toDynamicParameters() for j in bodies]
                                   ) if bodies else np.zeros(0)

    def rows(self, positions, velocities, accelerations, readings,
             width=FRICTION_VELOCITY):
        """
        Return (A (N, m, size), y (N, m)) of N samples of the arm moving, nothing touching.

        y are the readings in the rows' units with the calibration's bias taken out; width:
        the Coulomb term's smoothing [rad/s].
        """
        e, loads = self.estimator, self.estimator.loads
        probe, data, cols = loads.probe, self._data, self.columns
        n, m = len(positions), len(e.usable)
        a = np.zeros((n, m, self.size))
        q_p = pin.neutral(probe)
        v_p, a_p = np.zeros(probe.nv), np.zeros(probe.nv)
        body_columns = np.concatenate([np.arange(PARAMETERS * (j - 1), PARAMETERS * j)
                                       for j in self._probe_body]) if self._probe_body else []
        w_t = -loads.sensor_rows(e.rows).T
        for k in range(n):
            q_p[loads.probe_q] = e.robot.configuration(positions[k])
            v_p[loads.probe_v] = velocities[k]
            a_p[loads.probe_v] = accelerations[k]
            y_k = pin.computeJointTorqueRegressor(probe, data, q_p, v_p, a_p)
            a[k, :, cols.inertial] = w_t @ y_k[:, body_columns]
        a[:, np.arange(m), np.arange(m) + cols.offsets.start] = self._scale
        w = velocities[:, self.friction_joint]
        a[:, cols.friction_sensors, cols.viscous.start + self._friction] = self._scale_f * w
        self.set_coulomb(a, velocities, width)
        y = gauge_part(readings, e.usable_index, e.bias, e.scale)
        return a, y

    def set_coulomb(self, a, velocities, width):
        """Write the Coulomb columns of rows `a` for a smoothing `width` [rad/s]."""
        cols = self.columns
        w = velocities[:, self.friction_joint]
        a[:, cols.friction_sensors, cols.coulomb.start + self._friction] = (
            self._scale_f * coulomb(w, width))
