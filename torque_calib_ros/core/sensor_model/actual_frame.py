"""
The actual sensing frame {i'} of a torque sensor (paper section 3.2, eqs. 9-17).

i'T_i = Trans(l_x, l_y, 0) Rot(y, alpha_y) Rot(x, alpha_x) is the pose of the nominal frame
in the actual one. The sensor reads z = gamma * tau_z' + bias: torque about the actual z axis.
Compliance order everywhere: C = [Cfx, Cfy, Cfz, Ctx, Cty, Ctz].
"""
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ActualFrame:
    gamma: float      # scale: gauge output per N m about the actual axis (> 0)
    alpha_x: float    # rad
    alpha_y: float    # rad
    l_x: float        # m
    l_y: float        # m

    def as_vector(self):
        return np.array([self.gamma, self.alpha_x, self.alpha_y, self.l_x, self.l_y])


def nominal_in_actual_rotation(alpha_x, alpha_y):
    """i'R_i = Rot(y, alpha_y) Rot(x, alpha_x) (eqs. 10-11)."""
    cx, sx, cy, sy = np.cos(alpha_x), np.sin(alpha_x), np.cos(alpha_y), np.sin(alpha_y)
    return np.array([[cy, sx * sy, cx * sy],
                     [0.0, cx, -sx],
                     [-sy, sx * cy, cx * cy]])


def actual_frame_from_compliance(c):
    """Eqs. 13-17, with eq. 17 corrected (sin ax sin ay, i.e. l_y = -C_f . R1 / gamma)."""
    cfx, cfy, cfz, ctx, cty, ctz = np.asarray(c, dtype=float)
    gamma = float(np.sqrt(ctx**2 + cty**2 + ctz**2))                    # (13)
    ax = float(np.arctan2(cty, ctz))                                     # (14)
    ay = float(np.arctan2(-ctx, np.hypot(cty, ctz)))                     # (15)
    lx = (cfy * np.cos(ax) - cfz * np.sin(ax)) / gamma                   # (16)
    ly = -(cfx * np.cos(ay) + cfy * np.sin(ax) * np.sin(ay)
           + cfz * np.cos(ax) * np.sin(ay)) / gamma                      # (17), corrected
    return ActualFrame(gamma, ax, ay, float(lx), float(ly))


def compliance_from_actual_frame(frame):
    """Map the 5-parameter model back to C: C_tau = gamma R3, C_f = gamma (l_x R2 - l_y R1)."""
    r = nominal_in_actual_rotation(frame.alpha_x, frame.alpha_y)
    c_tau = frame.gamma * r[2]
    c_f = frame.gamma * (frame.l_x * r[1] - frame.l_y * r[0])
    return np.concatenate([c_f, c_tau])


def axial_sensitivity(c):
    """Return kappa = C_f . R3 / gamma [m]: the part of C the 5-parameter model cannot hold."""
    c = np.asarray(c, dtype=float)
    gamma = np.linalg.norm(c[3:])
    return float(np.dot(c[:3], c[3:]) / gamma**2)


def axis_in_nominal(frame):
    """Actual sensing axis in nominal coordinates: (unit direction R3, point on the axis)."""
    r = nominal_in_actual_rotation(frame.alpha_x, frame.alpha_y)
    return r[2].copy(), -(frame.l_x * r[0] + frame.l_y * r[1])


def sensing_row(frame):
    """Return e with tau_z' = e . L: the actual-frame torque as a function of the nominal load."""
    return compliance_from_actual_frame(frame) / frame.gamma


def propagate_covariance(function, c, cov_c, step=1e-7):
    """First-order covariance of function(C) (a vector; angles wrapped) from that of C."""
    c = np.asarray(c, dtype=float)
    columns = []
    scale = max(np.linalg.norm(c), 1e-300)
    for k in range(6):
        dc = np.zeros(6)
        dc[k] = step * scale
        diff = np.atleast_1d(function(c + dc) - function(c - dc))
        columns.append(diff / (2 * dc[k]))
    jac = np.stack(columns, axis=1)
    return jac @ np.asarray(cov_c) @ jac.T


def actual_frame_covariance(c, cov_c):
    """First-order covariance of [gamma, ax, ay, lx, ly] from the covariance of C."""
    def frame_vector(x):
        return actual_frame_from_compliance(x).as_vector()
    base = frame_vector(c)
    return propagate_covariance(lambda x: _wrap_angles(frame_vector(x) - base), c, cov_c)


def _wrap_angles(difference):
    difference = np.array(difference)
    difference[1:3] = (difference[1:3] + np.pi) % (2 * np.pi) - np.pi
    return difference


def fit_actual_frame(loads, readings, initial, bias, noise_variance, iterations=20,
                     tolerance=1e-10):
    """
    Fit the 5-parameter model z = gamma tau_z'(L) + b to the samples (Gauss-Newton).

    Eqs. 13-17 applied to a free fit drop the part of C_f along R3 without regard to how well
    each coefficient is known; refitting the constrained model to the data does not.
    Start from `initial` (eqs. 13-17). The covariance of [gamma, ax, ay, lx, ly, b] comes
    from the sensor noise (`noise_variance`, from the full fit), not from this model's own
    residual: an axial sensitivity the model cannot hold is misfit, not uncertainty.
    Returns (frame, bias, covariance (6, 6), residual RMS of this model).
    """
    loads = np.asarray(loads, dtype=float)
    z = np.asarray(readings, dtype=float)
    p = np.append(initial.as_vector(), bias)
    scale = np.maximum(np.abs(p), [1e-9, 0.1, 0.1, 0.01, 0.01, 1.0])

    def predict(params):
        return loads @ compliance_from_actual_frame(ActualFrame(*params[:5])) + params[5]

    for _ in range(iterations):
        residual = z - predict(p)
        jac = np.empty((len(z), 6))
        for k in range(6):
            step = np.zeros(6)
            step[k] = 1e-6 * scale[k]
            jac[:, k] = (predict(p + step) - predict(p - step)) / (2 * step[k])
        delta = np.linalg.lstsq(jac * scale, residual, rcond=None)[0] * scale
        p = p + delta
        if np.all(np.abs(delta) <= tolerance * scale):
            break
    residual = z - predict(p)
    cov = noise_variance * np.linalg.pinv((jac * scale).T @ (jac * scale)) * np.outer(scale, scale)
    frame = ActualFrame(*(float(v) for v in p[:5]))
    if frame.gamma < 0:   # the same model with the axis reversed: keep gamma > 0
        frame = actual_frame_from_compliance(compliance_from_actual_frame(frame))
    return frame, float(p[5]), cov, float(np.sqrt(np.mean(residual**2)))


def compliance_in_actual_frame(c, frame):
    """
    Express a compliance row in the actual sensing frame: C' with z = C' . L'.

    L' = Ad L moves the load from the nominal frame to the actual one (f' = R f,
    m' = R m + p x R f, R and p = (l_x, l_y, 0) from i'T_i), so C' = Ad^-T C. The
    5-parameter model becomes [0, 0, 0, 0, 0, gamma]: what is left is crosstalk the actual
    frame does not explain (the axial sensitivity, for the full model).
    """
    r = nominal_in_actual_rotation(frame.alpha_x, frame.alpha_y)
    p = np.array([frame.l_x, frame.l_y, 0.0])
    skew = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
    adjoint = np.zeros((6, 6))
    adjoint[:3, :3] = r
    adjoint[3:, 3:] = r
    adjoint[3:, :3] = skew @ r
    return np.linalg.solve(adjoint.T, np.asarray(c, dtype=float))
