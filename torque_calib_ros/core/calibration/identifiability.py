"""
Is a sensor's compliance determined by the samples? If not, why, and what to do.

With gravity as the only load two traps are physical, not numerical (NOTES section 2):
an axis that stays parallel to gravity never sees torque about itself, and a sensor whose
loads all have their centre of mass on one line never sees the moment about that line.
"""
import numpy as np

from torque_calib_ros.core.sensor_model.compliance import PARAMETER_NAMES

# Beyond these one-sigma uncertainties the parameters would be mostly noise.
MAX_GAMMA_REL_STD = 0.05
MAX_ANGLE_STD = np.deg2rad(2.0)
MAX_OFFSET_STD = 0.010   # m
# Torque about the nominal axis this much smaller than the bending torques: never excited,
# or (second ratio) too weakly to calibrate.
AXIS_EXCITATION_RATIO = 1e-3
WEAK_AXIS_EXCITATION = 0.1
# A working gauge follows the load: the fit explains at least this share of its variance.
MIN_EXPLAINED = 0.5


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def unexcited_force_axis(fit):
    """
    Return k when the one undetermined parameter is Cf_k, else None.

    Force along nominal axis k is then never seen: every horizontal axis on an upright
    robot, where gravity stays normal to it.
    """
    if fit.null_space.shape[1] != 1:
        return None
    k = int(np.argmax(np.abs(fit.null_space[:, 0])))
    return k if k < 3 and abs(fit.null_space[k, 0]) > 1.0 - 1e-6 else None


def rank_deficiency_reason(loads, fit):
    """One line saying why the regressor lost rank and what the user should do."""
    loads = np.asarray(loads, dtype=float)
    bending = max(_rms(loads[:, 3]), _rms(loads[:, 4]))
    if _rms(loads[:, 5]) < AXIS_EXCITATION_RATIO * max(bending, 1e-300):
        return ('never sees torque about its own axis: gravity stays parallel to the axis in '
                'every pose (e.g. a base-yaw joint on an upright robot); tilt the mount and give '
                'the gravity vector in base coordinates, or load this axis another way')
    k = unexcited_force_axis(fit)
    if k is not None:
        return (f'never sees force along its nominal {"xyz"[k]} axis (gravity stays normal to '
                'it, e.g. a horizontal axis on an upright robot), so its axis offset is '
                'undetermined; tilt the mount and give the gravity vector in base coordinates')
    null = fit.null_space
    # The null directions, in units where every regressor column has the same size.
    size = np.sqrt(np.mean(np.hstack([loads, np.ones((len(loads), 1))])**2, axis=0))
    scaled = null * size[:, None]
    if np.linalg.norm(scaled[3:6]) > 0.3 * np.linalg.norm(scaled):
        return ('every load has its centre of mass on one line through this sensor (a single '
                'load point, or in line with the distal links), so the moment about that line '
                'is never excited; hang the weight at two or more points off that line, e.g. at '
                'both ends of a bar across the tool axis')
    worst = np.abs(null).sum(axis=1)
    names = [PARAMETER_NAMES[k] for k in np.argsort(worst)[::-1][:null.shape[1]]]
    return (f'the samples determine only {fit.rank} of 7 parameters (not {", ".join(names)}); '
            'add samples in more varied poses and with different loads')


def uncertainty_reason(loads, readings, residual_rms, frame_std, gamma):
    """Say why the fitted actual frame is too uncertain to be trusted; None when it is not."""
    rel_gamma = frame_std[0] / gamma
    angle = max(frame_std[1], frame_std[2])
    offset = max(frame_std[3], frame_std[4])
    if rel_gamma <= MAX_GAMMA_REL_STD and angle <= MAX_ANGLE_STD and offset <= MAX_OFFSET_STD:
        return None
    loads = np.asarray(loads, dtype=float)
    spread = float(np.var(readings))
    explained = 1.0 - residual_rms**2 / spread if spread > 0 else 0.0
    if explained < MIN_EXPLAINED:
        return (f'readings do not follow the load (the fit explains {100 * max(explained, 0):.0f} '
                '% of their variation); check the gauge, its wiring and the sensor layout')
    bending = max(_rms(loads[:, 3]), _rms(loads[:, 4]))
    if _rms(loads[:, 5]) < WEAK_AXIS_EXCITATION * bending:
        return ('barely sees torque about its own axis: gravity stays nearly parallel to it; '
                'tilt the mount further and give the gravity vector in base coordinates')
    return (f'poorly determined (gamma +-{100 * rel_gamma:.1f} %, axis +-{np.rad2deg(angle):.2f} '
            f'deg, offset +-{1000 * offset:.1f} mm); collect more samples in more varied poses '
            'or use a heavier calibration weight')
