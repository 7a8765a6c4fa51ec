"""
The estimator's dynamics: its parameters, and what its diagnostics say of the joint motion.

Velocities are the driver's (JointState.velocity) when it sends them, otherwise the
derivative of the positions over the header stamps; accelerations are always a filtered
derivative (core.model.joint_motion), run on every joint state as it arrives
(core.estimation.stream, in core.session.pipeline).
"""
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.sample_checks import DYNAMICS
from torque_calib_ros.core.model.joint_motion import CAUSAL_BANDWIDTH
from torque_calib_ros.nodes.plumbing.diagnostics import SECONDS_TO_MS
from torque_calib_ros.nodes.plumbing.parameters import ParameterSpec

# Above a few hundred Hz the derivative of joint states at usual rates is mostly noise.
MAX_BANDWIDTH = 1000.0   # Hz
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


def dynamics_status(dynamics, stream, bandwidth):
    """Diagnostic values since the last call: the velocity source, the delay, the segments."""
    values = {'dynamics': dynamics, 'differentiation_bandwidth_hz': f'{bandwidth:g}'}
    if stream is None:
        return values
    source, stages = stream.velocity_source()
    segments = stream.segments
    values.update({
        'velocity_source': source,
        'acceleration_delay_ms': f'{stages * stream.motion.delay * SECONDS_TO_MS:.1f}',
        # A jump or a gap restarts the filters and ends a still period (core/model/segments.py).
        'joint_stream_segments': segments.segment + 1,
        'pose_jumps': segments.jumps,
        'time_gaps': segments.gaps,
        # Dropped, never differentiated (core/model/segments.py): a stamp that did not
        # advance, and a driver's stale read.
        'joint_states_stamp_not_advancing': segments.repeated,
        'joint_states_stale_reads': segments.stale,
        # Where the identified model extrapolates (core/sensor_model/dynamics_model.py).
        'beyond_identification_range': stream.ranges.beyond,
        'beyond_identification_range_by_joint': ', '.join(
            f'{j}: {n}' for j, n in stream.ranges.counts().items()) or 'none'})
    return values
