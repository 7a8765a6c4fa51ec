"""The estimator's fault monitor in ROS terms: its parameters and its DiagnosticStatus."""
import math

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
import numpy as np

from torque_calib_ros.core.monitoring.fault_monitor import MonitorSettings
from torque_calib_ros.core.session.settings import StreamSettings
from torque_calib_ros.nodes.plumbing.parameters import ParameterSpec

_DEFAULTS = MonitorSettings()
# A gauge whose live noise is this many times its calibration's is named on /diagnostics.
NOISY_RATIO = 2.0
FAULT_PARAMETERS = (
    ParameterSpec('exclude_faulty', _DEFAULTS.exclude_faulty, 'leave a sensor the fault '
                  'monitor names out of the solve while the others determine the wrench; '
                  'false: report only.'),
    ParameterSpec('fault_window', _DEFAULTS.window, 'samples summed by the residual '
                  'chi-square test (50 = 0.1 s at 500 Hz).', limits=(2, 100000)),
    ParameterSpec('fault_hold_time', _DEFAULTS.hold_time, 'an excluded sensor is re-admitted '
                  'after being in the consistent set (its own residual clear) this long; '
                  'sooner, after one window, when its own fault was seen to end and the '
                  'rest need it [s].', limits=(0.0, 3600.0)),
    ParameterSpec('stuck_time', _DEFAULTS.stuck_time, 'a gauge unchanged this long while '
                  'the others change is stuck [s].', limits=(1e-3, 60.0)),
    ParameterSpec('jump_sigma', _DEFAULTS.jump_sigma, 'a one-sample change of one gauge, in '
                  'noise sigmas, that the others do not share is a jump.',
                  limits=(1.0, 1e9)),
    ParameterSpec('fault_sync_tolerance', StreamSettings().fault_sync_tolerance, 'unstamped '
                  '(array) gauges: the residual and jump checks use only samples that arrived '
                  'at most this long after or before their joint state [s] (stamped ones: '
                  'those of the same instant or interpolated between two joint states).',
                  limits=(0.0, 1.0)),
    ParameterSpec('range_margin', _DEFAULTS.range_margin, 'readings beyond the range seen in '
                  'calibration by this fraction of its span are saturated or absurd.',
                  limits=(0.0, 1e6)),
    ParameterSpec('fault_dynamics_error', _DEFAULTS.dynamics_error, 'moving arm: the '
                  "error of the links' inertial and Coriolis loads, as a fraction of them, "
                  'that the residual and jump checks allow (with the lag of the '
                  "differentiated joint accelerations); raise it when the URDF's inertias "
                  'are rough.', limits=(0.0, 10.0)),
)


def monitor_settings(p):
    return MonitorSettings(window=p['fault_window'], hold_time=p['fault_hold_time'],
                           stuck_time=p['stuck_time'], jump_sigma=p['jump_sigma'],
                           range_margin=p['range_margin'], exclude_faulty=p['exclude_faulty'],
                           dynamics_error=p['fault_dynamics_error'])


def fault_status(name, hardware_id, result, monitor=None):
    """Build the status of the last MonitorResult: ERROR while any sensor is suspect."""
    suspects = result.suspects if result is not None else {}
    trouble = result is not None and (suspects or not result.publish)
    level = DiagnosticStatus.ERROR if trouble else DiagnosticStatus.OK
    message = 'no sample yet' if result is None else result.message
    values = [KeyValue(key='suspect_sensors', value=','.join(suspects) or 'none'),
              KeyValue(key='excluded_sensors',
                       value=','.join(result.excluded) if result and result.excluded
                       else 'none')]
    if result is not None and result.estimate is not None:
        # The consistent set the published wrench is solved on.
        values.append(KeyValue(key='sensors_in_solve', value=','.join(result.used)))
        # What the solve on the sensors in use expects: with one excluded, the reduced
        # solve's own figure (its covariance, from the calibration's noise).
        cov = result.estimate.covariance
        values.append(KeyValue(key='expected_force_error_n',
                               value=f'{math.sqrt(max(0.0, float(np.trace(cov[:3, :3])))):.3g}'))
    if monitor is not None:
        # Samples paired with joint states of another instant are not residual-tested.
        values.append(KeyValue(key='residual_tested_samples',
                               value=f'{monitor.checked} of {monitor.samples}'))
        ratio = monitor.live_noise_ratio()
        if ratio is not None:
            values.append(KeyValue(key='live_noise_ratio', value=', '.join(
                f'{n} {r:.2f}' for n, r in zip(monitor.names, ratio))))
            noisy = [n for n, r in zip(monitor.names, ratio) if r > NOISY_RATIO]
            values.append(KeyValue(key='noisy_sensors', value=','.join(noisy) or 'none'))
    values += [KeyValue(key=sensor, value=reason) for sensor, reason in suspects.items()]
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=values)
