"""
The calibrate node's parameters: their specs (defaults, ranges, help), checks, values now.

Settings holds the values in force: the load on the tool now, what ~/compute and auto
capture use.
"""
import math

import numpy as np
from rcl_interfaces.msg import SetParametersResult

from torque_calib_ros.core.calibration.fit import MIN_SAMPLES
from torque_calib_ros.core.calibration.link_inertia import MODES
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.sample_checks import MODELS
from torque_calib_ros.core.model.robot import STANDARD_GRAVITY
from torque_calib_ros.core.model.stillness import STILL_VELOCITY
from torque_calib_ros.core.sensor_model.calibration import DEFAULT_COM_PRIOR, DEFAULT_MASS_PRIOR
from torque_calib_ros.nodes.plumbing.parameters import (ParameterSpec, ROBOT_SOURCE_PARAMETERS,
                                                        SYNC_PARAMETERS)

FIT_MODELS = ('auto',) + MODELS
MAX_MASS = 1000.0   # kg


def parameters():
    return ROBOT_SOURCE_PARAMETERS + SYNC_PARAMETERS + (
        ParameterSpec('sensors_file', '', 'sensor layout YAML (required; e.g. the '
                      "package's config/sensors.yaml for the bundled arm)."),
        ParameterSpec('output_file', 'calibration.yaml', 'where ~/compute writes the '
                      'calibration (atomically).'),
        ParameterSpec('journal_file', '', 'samples CSV, appended and flushed per sample '
                      'and resumed on restart; empty = beside output_file '
                      '(<output>.samples.csv).'),
        ParameterSpec('load_mass', 0.0, 'the known weight on the tool now [kg] (0 = '
                      'unloaded); each sample records the value in force when taken.',
                      read_only=False, limits=(0.0, MAX_MASS)),
        ParameterSpec('load_com', [0.0, 0.0, 0.0], 'its centre of mass in the ee frame '
                      '[x, y, z] [m].', read_only=False,
                      constraints='Three finite numbers.'),
        ParameterSpec('gravity', list(STANDARD_GRAVITY), 'gravity in base coordinates '
                      '[m/s^2]: not straight down when the base is mounted tilted (the sim '
                      'logs its value).'),
        ParameterSpec('model', 'auto', 'model ~/compute chooses: auto picks the one with '
                      'the lower held-out force error.', read_only=False,
                      constraints='One of: ' + ', '.join(FIT_MODELS) + '.'),
        ParameterSpec('link_inertia', 'identify', "identify: ~/compute fits the links' mass "
                      'and CoM with the sensors when the samples can (unloaded plus the '
                      'weight at two or more points); urdf: keep the URDF inertials.',
                      read_only=False, constraints='One of: ' + ', '.join(MODES) + '.'),
        ParameterSpec('mass_prior', DEFAULT_MASS_PRIOR, 'one sigma of the prior on each '
                      'link mass, relative to the URDF.', read_only=False, limits=(1e-6, 1.0)),
        ParameterSpec('com_prior', DEFAULT_COM_PRIOR, 'one sigma of the prior on each link '
                      'CoM coordinate [m].', read_only=False, limits=(1e-6, 0.5)),
        ParameterSpec('auto_capture', True, 'take a sample whenever the joints have been '
                      'still for still_time.', read_only=False),
        ParameterSpec('still_time', 0.5, 'joints still this long make a still period '
                      '[s].', limits=(0.0, 600.0)),
        ParameterSpec('still_velocity', STILL_VELOCITY, 'joints slower than this are still '
                      '[rad/s].', limits=(0.0, 100.0)),
        ParameterSpec('average_window', 0.3, 'gauges are averaged over the last this '
                      'many seconds of the still period [s].', limits=(0.001, 600.0)),
        ParameterSpec('min_samples', MIN_SAMPLES, '~/compute refuses with fewer samples.',
                      limits=(MIN_SAMPLES, 10**9)),
        ParameterSpec('excitation_file', '', 'where ~/record_excitation records a run of '
                      'the arm moving (samples CSV with v: columns, flushed every 0.5 s); '
                      'empty = beside output_file (<output>.excitation.csv).'),
        ParameterSpec('dynamics_output_file', '', 'where ~/identify_dynamics writes '
                      "output_file's calibration with the dynamics identified from the run; "
                      'empty = beside output_file (<output>.dynamics.yaml).'),
        ParameterSpec('max_excitation_time', 300.0, '~/record_excitation stops by itself '
                      'after this long [s].', limits=(1.0, 3600.0)),
        ParameterSpec('write_report', True, '~/compute also writes a report PNG beside '
                      'output_file (<output>.report.png: residuals, crosstalk, predicted vs '
                      'measured).', read_only=False),
    )


def check_load_com(value):
    values = list(value)
    if len(values) != 3 or not all(isinstance(v, float) and math.isfinite(v) for v in values):
        raise InputError(f'load_com must be 3 finite numbers [x, y, z] in m, got {values}')
    return np.array(values)


def check_changed_parameter(name, value):
    """Raise InputError with the reason when `value` is not acceptable for `name`."""
    if name == 'load_com':
        check_load_com(value)
    elif name == 'load_mass' and not (math.isfinite(value) and value >= 0.0):
        raise InputError(f'load_mass must be >= 0 kg, got {value}')
    elif name == 'model' and value not in FIT_MODELS:
        raise InputError(f'model must be one of {", ".join(FIT_MODELS)}, got {value!r}')
    elif name == 'link_inertia' and value not in MODES:
        raise InputError(f'link_inertia must be one of {", ".join(MODES)}, got {value!r}')


def check_parameters(p):
    """Check the declared parameters at start-up: -> p; InputError with the reason."""
    if not p['sensors_file']:
        raise InputError('parameter sensors_file is required (the sensor layout YAML)')
    check_changed_parameter('model', p['model'])
    check_changed_parameter('link_inertia', p['link_inertia'])
    gravity = list(p['gravity'])
    if len(gravity) != 3 or not all(math.isfinite(g) for g in gravity):
        raise InputError(f'gravity must be 3 finite numbers, got {gravity}')
    return p


# Read where they are used: a change takes effect at the next sample or call.
RUN_TIME = ('model', 'auto_capture', 'write_report', 'link_inertia', 'mass_prior', 'com_prior')
LOAD = ('load_mass', 'load_com')


class Settings:
    """
    The calibrate node's parameters in force, changed at run time through validate/apply.

    p: the parameters by name (those of RUN_TIME kept current); load_mass, load_com: the
    load on the tool now. on_load_changed(): called when an operator changes the load.
    """

    def __init__(self, p, logger, on_load_changed):
        self.p = p
        self.load_mass = p['load_mass']
        self.load_com = check_load_com(p['load_com'])
        self.logger = logger
        self.on_load_changed = on_load_changed

    def validate(self, params):
        """Refuse a value with the reason (the node's on-set-parameters callback)."""
        for param in params:
            try:
                check_changed_parameter(param.name, param.value)
            except InputError as e:
                return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def apply(self, params):
        """Put the new values in force (the node's post-set-parameters callback)."""
        for param in params:
            if param.name == 'load_mass':
                self.load_mass = param.value
            elif param.name == 'load_com':
                self.load_com = check_load_com(param.value)
            elif param.name in RUN_TIME:
                self.p[param.name] = param.value
        if any(p.name in LOAD for p in params):
            self.on_load_changed()
            self.logger.info(f'load now {self.load_mass:.3f} kg at {self.load_com.tolist()} m')
