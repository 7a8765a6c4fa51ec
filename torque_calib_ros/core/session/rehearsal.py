"""
A rehearsal of a pipeline before its first message: every kernel compiled or loaded.

The node calls it before it subscribes, so that no message waits for a compilation.
"""
import time

import numpy as np

# Dummy samples a rehearsal feeds: past the fault monitor's noise warm-up (100 samples), so
# that its residual test runs too.
REHEARSAL_SAMPLES = 160


def rehearse(pipeline, copy, samples=REHEARSAL_SAMPLES):
    """
    Feed `copy`, a throwaway pipeline made as `pipeline`, dummy samples: -> the seconds.

    The copy has its own fault monitor, filters, pairing and stamp order, so nothing of
    `pipeline` changes; what it does is call every kernel of the pipeline (the joint
    stream's, the step's, the monitor's) once. Joint states swaying about a pose in the
    joint ranges, half without velocities (both filter stages) and half with; gauges that
    agree but for the calibration's noise, so that the residual test runs.
    """
    start = time.perf_counter()
    estimator = pipeline.estimator
    pose = dummy_pose(estimator)
    rng = np.random.default_rng(0)
    for k in range(samples):
        t = k * 1e-3
        q = pose + 1e-3 * np.sin(5.0 * t)
        copy.joint_state(t, t, q, None if k < samples // 2 else np.full(len(q), 5e-3))
        copy.gauge(agreeing(estimator, q, rng), t, t)
    return time.perf_counter() - start


def dummy_pose(estimator):
    """
    Return a pose for dummy samples: 0.6 of each joint's range, 0.4 rad without one.

    Off the middle of the ranges, which is often a singular pose (a straight arm), where the
    fault monitor's residual test pauses.
    """
    lower, upper = estimator.robot.position_limits()
    finite = np.isfinite(lower) & np.isfinite(upper)
    pose = np.full(len(lower), 0.4)
    pose[finite] = lower[finite] + 0.6 * (upper[finite] - lower[finite])
    return pose


def agreeing(estimator, positions, rng):
    """Gauge readings of no external wrench at a still pose, with the calibration's noise."""
    z = readings_of(estimator, positions)
    z[estimator.usable] += rng.normal(0.0, 1.0, len(estimator.usable)) * estimator.gauge_noise
    return z


def readings_of(estimator, positions, wrench=None):
    """
    Return the gauge readings of a still pose whose rows say `wrench` (None: no contact).

    wrench: F as the rows take it (base axes at the ee). The rows are affine in the
    readings: two systems give each usable gauge's reading.
    """
    e = estimator
    z = np.zeros(len(e.sensor_names))
    zero = e.linear_system(positions, z)
    z[e.usable] = 1.0
    scale = e.linear_system(positions, z).y - zero.y
    z[e.usable] = (-zero.y / scale if wrench is None
                   else (zero.a @ np.asarray(wrench, dtype=float) - zero.y) / scale)
    return z
