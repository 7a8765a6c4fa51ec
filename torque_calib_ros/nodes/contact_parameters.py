"""The estimator's parameters for zero, payload, filtered output and the at-rest check."""
from torque_calib_ros.core.contact.features import check_deadband, ContactSettings
from torque_calib_ros.core.contact.payload import MAX_PAYLOAD_MASS, MIN_POSES
from torque_calib_ros.nodes.plumbing.parameters import ParameterSpec

_DEFAULTS = ContactSettings()
CONTACT_PARAMETERS = (
    ParameterSpec('payload_mass', 0.0, 'mass of the payload on the tool (gripper, part) '
                  '[kg]: its weight is taken out of ee_wrench, which is then the contact '
                  'wrench only.', read_only=False, limits=(0.0, MAX_PAYLOAD_MASS)),
    ParameterSpec('payload_com', [0.0, 0.0, 0.0], "the payload's centre of mass in the ee "
                  'frame [x, y, z] [m].', read_only=False,
                  constraints='Three finite numbers.'),
    ParameterSpec('apply_identified_payload', True, '~/identify_payload sets payload_mass '
                  'and payload_com to what it found.', read_only=False),
    ParameterSpec('identify_periods', _DEFAULTS.identify_periods, '~/identify_payload fits '
                  'the most recent this many still periods (at least '
                  f'{MIN_POSES} are needed, in different orientations).',
                  limits=(MIN_POSES, 100000)),
    ParameterSpec('zero_window', _DEFAULTS.zero_window, '~/zero averages the last this many '
                  'seconds at rest; a still period this long counts for ~/identify_payload '
                  '[s].', limits=(0.01, 600.0)),
    ParameterSpec('still_velocity', _DEFAULTS.still_velocity, 'joints slower than this are '
                  'still [rad/s].', limits=(0.0, 100.0)),
    ParameterSpec('filter_cutoff', _DEFAULTS.filter_cutoff, 'cutoff of the first-order '
                  'low-pass filter behind ee_wrench_filtered [Hz].', read_only=False,
                  limits=(0.01, 1e4)),
    ParameterSpec('filter_deadband', list(_DEFAULTS.filter_deadband), 'per axis of '
                  "ee_wrench_filtered [fx, fy, fz, tx, ty, tz] (N, N m): each component's "
                  'magnitude less this, zero within it; zeros: off.',
                  constraints='Six non-negative numbers.'),
    ParameterSpec('rest_check_time', _DEFAULTS.rest_check_time, 'diagnostics warn when the '
                  'arm has been still this long [s] and the mean wrench stays '
                  'rest_check_threshold standard deviations from zero.',
                  limits=(0.1, 3600.0)),
    ParameterSpec('rest_check_threshold', _DEFAULTS.rest_check_threshold, 'the at-rest '
                  "check's limit, in standard deviations of the wrench (Mahalanobis "
                  'distance).', limits=(1.0, 1e6)),
)


def contact_settings(p):
    """Return the ContactSettings of the node's contact parameters."""
    return ContactSettings(p['still_velocity'], p['zero_window'], p['identify_periods'],
                           p['filter_cutoff'], p['rest_check_time'], p['rest_check_threshold'],
                           check_deadband(p['filter_deadband']))
