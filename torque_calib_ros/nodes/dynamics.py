"""
The estimator's dynamics: its parameters, and q, q-dot, q-ddot of each joint state.

Velocities are the driver's (JointState.velocity) when it sends them, otherwise the
derivative of the positions over the header stamps; accelerations are always a filtered
derivative (core.joint_motion), run on every joint state as it arrives.
"""
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation import DYNAMICS
from torque_calib_ros.core.joint_motion import CAUSAL_BANDWIDTH, JointMotion
from torque_calib_ros.nodes.diagnostics import SECONDS_TO_MS
from torque_calib_ros.nodes.pairing import JointSample
from torque_calib_ros.nodes.parameters import ParameterSpec

# Above a few hundred Hz the derivative of joint states at usual rates is mostly noise.
MAX_BANDWIDTH = 1000.0   # Hz
# Joint motion below this (rad/s, rad/s^2) loads a sensor by far less than any gauge
# resolves: the model's still path then gives the same wrench at a third of the cost. The
# filters' outputs decay towards zero after a move but reach it only after many seconds.
AT_REST = 1e-9

DYNAMICS_PARAMETERS = (
    ParameterSpec('dynamics', 'full', "full: the links' (and the payload's) inertial and "
                  'Coriolis loads from the joint velocities and accelerations are taken out, '
                  'so a moving arm reads no phantom contact; static: their weight only '
                  '(exact while still). Without link inertias in the URDF it is static.',
                  constraints='One of: ' + ', '.join(DYNAMICS) + '.'),
    ParameterSpec('differentiation_bandwidth', CAUSAL_BANDWIDTH, 'bandwidth of the '
                  'filters that differentiate joint states [Hz]: each stage (acceleration '
                  'from velocities; velocity from positions when the joint states carry '
                  'none) delays by 0.32 / bandwidth s.', limits=(0.01, MAX_BANDWIDTH)),
)


def check_dynamics(p):
    """Refuse a bad dynamics value with one line (the bandwidth's range is declared)."""
    if p['dynamics'] not in DYNAMICS:
        raise InputError(f'dynamics must be one of {", ".join(DYNAMICS)}, '
                         f'got {p["dynamics"]!r}')


def motion(sample):
    """-> (velocities, accelerations) of a JointSample for the estimator; None at rest."""
    v, a = sample.velocities, sample.accelerations
    if v is None or (max(map(abs, v)) < AT_REST and max(map(abs, a)) < AT_REST):
        return None, None
    return v, a


class JointStates:
    """Each joint state as a JointSample with its velocities and accelerations."""

    def __init__(self, bandwidth):
        self.motion = JointMotion(bandwidth)
        self.measured = self.differentiated = 0

    def sample(self, stamp, arrival, positions, velocities):
        if velocities is None:
            self.differentiated += 1
        else:
            self.measured += 1
        v, a = self.motion.update(stamp, positions, velocities)
        return JointSample(stamp, arrival, positions, v, a)

    def status(self):
        """Diagnostic values of the period since the last call: velocity source, delay."""
        source = ('none' if not (self.measured or self.differentiated) else
                  'measured' if not self.differentiated else
                  'differentiated' if not self.measured else
                  f'mixed ({self.measured} measured, {self.differentiated} differentiated)')
        stages = 1 if source == 'measured' else 2
        self.measured = self.differentiated = 0
        return {'velocity_source': source,
                'differentiation_bandwidth_hz': f'{self.motion.bandwidth:g}',
                'acceleration_delay_ms': f'{stages * self.motion.delay * SECONDS_TO_MS:.1f}'}
