"""
A moving arm for the offline dynamics experiments: joint sinusoids and slow pushes.

Every joint swings about a random pose at one frequency with its own phase, so that each
reaches the same peak speed; the tool is pushed by forces that rise and fall smoothly, a
new random direction and size every PUSH_PERIOD.
"""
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
