"""
The estimator's dynamics: its parameters, and what its diagnostics say of the joint motion.

Velocities are the driver's (JointState.velocity) when it sends them, otherwise the
derivative of the positions over the header stamps; accelerations are always a filtered
derivative (core.model.joint_motion), run on every joint state as it arrives
(core.estimation.stream, in core.session.pipeline).
"""
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.momentum import (check_estimator,
                                                       DEFAULT_ESTIMATOR_BANDWIDTH, ESTIMATORS,
                                                       INVERSE_DYNAMICS)
from torque_calib_ros.core.estimation.sample_checks import DYNAMICS
from torque_calib_ros.core.model.joint_motion import CAUSAL_BANDWIDTH
from torque_calib_ros.core.session.step_test import STEP_FORCE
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
    ParameterSpec('estimator', INVERSE_DYNAMICS, "how the links' loads meet the gauges in "
                  'time (core/estimation/momentum.py): inverse_dynamics = the differentiated '
                  'accelerations, the rest as measured (no delay for a contact, a phantom '
                  'force in fast moves); consistent = every term through one second-order '
                  'filter at estimator_bandwidth, the inertial one in momentum form (no '
                  "acceleration, no lag mismatch); observer = De Luca's first-order "
                  "momentum observer, gain 2 pi estimator_bandwidth. Each output's measured "
                  'step delay is on /diagnostics.',
                  constraints='One of: ' + ', '.join(ESTIMATORS) + '.'),
    ParameterSpec('estimator_bandwidth', DEFAULT_ESTIMATOR_BANDWIDTH, 'bandwidth of the '
                  "consistent and observer estimators' filter [Hz]: ee_wrench's.",
                  limits=(0.01, MAX_BANDWIDTH)),
)


def check_dynamics(p):
    """Refuse a bad dynamics or estimator value with one line (the ranges are declared)."""
    if p['dynamics'] not in DYNAMICS:
        raise InputError(f'dynamics must be one of {", ".join(DYNAMICS)}, '
                         f'got {p["dynamics"]!r}')
    check_estimator(p['estimator'], p['estimator_bandwidth'])


def step_status(pipeline):
    """Each output's measured step response (core/session/step_test.py), by key."""
    try:
        interval, responses = pipeline.step_response()
    except InputError as e:
        return {'step_test': str(e)}
    values = {'step_test_rate_hz': f'{1.0 / interval:.4g}'}
    for output, r in responses.items():
        values.update({f'{output}_delay_50_ms': f'{r.delay * SECONDS_TO_MS:.2f}',
                       f'{output}_rise_10_90_ms': f'{r.rise * SECONDS_TO_MS:.2f}',
                       f'{output}_step_gain': f'{r.gain:.4f}'})
    return values


def step_text(pipeline):
    """Say each output's step response at the interval assumed before the stream starts."""
    try:
        interval, responses = pipeline.step_response()
    except InputError as e:
        return f'no step test: {e}'
    return (f'a {STEP_FORCE:g} N contact step at {1.0 / interval:.4g} Hz (measured again '
            "at the stream's own rate, on /diagnostics): "
            + '; '.join(f'{name} {r.text()}' for name, r in responses.items()))


def dynamics_status(dynamics, pipeline, p):
    """
    Return the diagnostic values since the last call.

    The estimator and its outputs' measured delays, the velocity source, the accelerations'
    delay, the segments.
    """
    values = {'dynamics': dynamics,
              'differentiation_bandwidth_hz': f'{p["differentiation_bandwidth"]:g}',
              'estimator': p['estimator'],
              'estimator_bandwidth_hz': f'{p["estimator_bandwidth"]:g}'}
    if pipeline is None:
        return values
    values.update(step_status(pipeline))
    stream = pipeline.stream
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
