"""
A moving arm for the offline dynamics experiments: joint sinusoids and slow pushes.

Every joint swings about a random pose at one frequency with its own phase, so that each
reaches the same peak speed; the tool is pushed by forces that rise and fall smoothly, a
new random direction and size every PUSH_PERIOD. Or the arm goes from pose to pose as an
industrial controller moves it: a trapezoidal speed profile, its acceleration in steps.
"""
import math

import numpy as np

from torque_calib_ros.sim.truth import random_positions, random_wrenches

MOTION_FREQUENCY = 0.3   # Hz
PUSH_PERIOD = 2.0        # s


def sinusoids(robot, stamps, peak_speed, rng, frequency=MOTION_FREQUENCY):
    """Return positions, velocities, accelerations (N, joints) at `stamps` [s]."""
    omega = 2.0 * np.pi * frequency
    amplitude = peak_speed / omega
    lower, upper = robot.position_limits()
    centre = random_positions(robot, 1, rng, span=np.pi - amplitude)[0]
    # Keep every swing inside the limits (LIMIT_MARGIN is what position_limits adds).
    margin = amplitude + 0.2
    centre = np.clip(centre, lower + margin, upper - margin)
    phase = rng.uniform(0.0, 2.0 * np.pi, len(centre))
    angle = omega * stamps[:, None] + phase
    return (centre + amplitude * np.sin(angle), amplitude * omega * np.cos(angle),
            -amplitude * omega**2 * np.sin(angle))


def trapezoid(start, end, acceleration, speed):
    """
    Move from `start` to `end` at a trapezoidal speed profile: -> (duration, state(t)).

    All joints arrive together; the one going furthest accelerates at `acceleration`
    [rad/s^2] up to `speed` [rad/s] (if it gets there), cruises and brakes, so every joint's
    acceleration steps at the profile's corners. state(t) -> (positions, velocities,
    accelerations) for t from 0; at rest at the ends outside (0, duration).
    """
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    distance = end - start
    longest = float(np.abs(distance).max())
    rest = np.zeros_like(start)
    if longest == 0.0:
        return 0.0, lambda t: (start.copy(), rest.copy(), rest.copy())
    # The path parameter s goes 0 -> 1 at these rates.
    accel, cruise = acceleration / longest, speed / longest
    ramp = cruise / accel
    if accel * ramp * ramp > 1.0:   # triangular: the top speed is never reached
        ramp = math.sqrt(1.0 / accel)
        cruise = accel * ramp
    duration = 2.0 * ramp + (1.0 - accel * ramp * ramp) / cruise

    def state(t):
        if not 0.0 < t < duration:
            return (start if t <= 0.0 else end).copy(), rest.copy(), rest.copy()
        if t < ramp:
            s, ds, dds = 0.5 * accel * t * t, accel * t, accel
        elif t <= duration - ramp:
            s, ds, dds = 0.5 * accel * ramp * ramp + cruise * (t - ramp), cruise, 0.0
        else:
            left = duration - t
            s, ds, dds = 1.0 - 0.5 * accel * left * left, accel * left, -accel
        return start + distance * s, distance * ds, distance * dds

    return duration, state


def pushes(stamps, rng, max_force=5.0):
    """External wrenches ON the tool (N, 6), ee axes: 0 to max_force, smooth, no moment."""
    segment = np.floor(stamps / PUSH_PERIOD).astype(int)
    peaks = random_wrenches(int(segment.max()) + 1 if len(stamps) else 0, rng, max_force)
    ramp = np.sin(np.pi * (stamps / PUSH_PERIOD - segment)) ** 2
    return peaks[segment] * ramp[:, None]


def encoder(positions, rng, step=0.0, noise=0.0):
    """Positions as an encoder reports them: white noise [rad], then quantised to `step`."""
    out = positions + rng.normal(0.0, noise, positions.shape) if noise else positions
    return np.round(out / step) * step if step else out
