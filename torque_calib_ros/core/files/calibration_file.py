"""
The calibration YAML: schema version 1, written atomically, read back with checks.

It embeds the resolved sensor layout, so estimation needs only the URDF and this file.
"""
import math

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.sample_checks import MODELS
from torque_calib_ros.core.files.atomic import write_atomic
from torque_calib_ros.core.files.dynamics_file import dynamics_document, read_dynamics
from torque_calib_ros.core.files.link_inertia_file import link_inertia_document, read_link_inertia
from torque_calib_ros.core.model.layout import load_yaml, parse_sign, SensorSpec
from torque_calib_ros.core.sensor_model.actual_frame import ActualFrame
from torque_calib_ros.core.sensor_model.calibration import Calibration, SensorCalibration
import yaml

FORMAT = 'torque_calib_ros/calibration'
VERSION = 1
_FRAME_KEYS = ('gamma', 'alpha_x', 'alpha_y', 'l_x', 'l_y')


def _floats(values):
    return [float(v) for v in values]


def _sensor_document(s):
    spec = s.spec
    doc = {'name': spec.name}
    if spec.joint is not None:
        doc['joint'] = spec.joint
    doc['nominal_frame'] = {'parent': spec.link, 'xyz': _floats(spec.xyz),
                            'rpy': _floats(spec.rpy)}
    doc['sign'] = int(spec.sign)
    doc['identifiable'] = bool(s.identifiable)
    doc['reason'] = s.reason
    doc['note'] = s.note
    doc['compliance'] = None if s.compliance is None else _floats(s.compliance)
    doc['bias'] = None if s.bias is None else float(s.bias)
    doc['bias_actual_frame'] = (None if s.bias_actual_frame is None
                                else float(s.bias_actual_frame))
    doc['crosstalk_percent'] = None if s.crosstalk_percent is None else float(s.crosstalk_percent)
    values = s.frame.as_vector() if s.frame is not None else [None] * 5
    for key, value in zip(_FRAME_KEYS, values):
        doc[key] = None if value is None else float(value)
    doc['std'] = (None if s.frame_std is None
                  else {k: float(v) for k, v in zip(_FRAME_KEYS, s.frame_std)})
    doc['axial_sensitivity'] = None if s.axial_sensitivity is None else float(s.axial_sensitivity)
    doc['residual_rms'] = float(s.residual_rms)
    doc['residual_rms_actual_frame'] = (None if s.residual_rms_actual_frame is None
                                        else float(s.residual_rms_actual_frame))
    doc['rank'] = int(s.rank)
    if s.reading_range is not None:
        doc['reading_range'] = _floats(s.reading_range)
    return doc


def calibration_document(cal):
    return {
        'format': FORMAT,
        'version': VERSION,
        'created': cal.created,
        'model': cal.model,
        'robot': {'urdf_sha256': cal.robot_fingerprint, 'base_frame': cal.base_frame,
                  'ee_frame': cal.ee_frame,
                  'locked_joints': {k: float(v) for k, v in cal.locked_joints.items()}},
        'gravity': _floats(cal.gravity),
        'link_gravity': bool(cal.link_gravity),
        'samples': int(cal.samples),
        'held_out_force_rms': {k: float(v) for k, v in cal.held_out_force_rms.items()},
        'goodness_of_fit': cal.goodness_of_fit,
        **link_inertia_document(cal.link_inertia),
        **dynamics_document(cal.dynamics),
        'sensors': [_sensor_document(s) for s in cal.sensors],
        'excluded_samples': [{'row': int(e['row']), 'reason': str(e['reason'])}
                             for e in cal.excluded_samples],
    }


HEADER = ('# torque_calib_ros calibration. Units: SI (N, N m, m, rad); compliance in gauge\n'
          '# units per N and per N m, order [Cfx, Cfy, Cfz, Ctx, Cty, Ctz]. Actual frame:\n'
          "# i'T_i = Trans(l_x, l_y, 0) Rot(y, alpha_y) Rot(x, alpha_x);\n"
          "# gauge = gamma tau_z' + bias.\n")


def write_calibration(path, cal):
    text = yaml.safe_dump(calibration_document(cal), sort_keys=False, default_flow_style=None,
                          width=120)
    write_atomic(path, HEADER + text)


class _Reader:
    """Typed access to a YAML mapping with one-line errors that say where."""

    def __init__(self, doc, where):
        if not isinstance(doc, dict):
            raise InputError(f'{where}: expected a mapping')
        self.doc, self.where = doc, where

    def get(self, key, kind, optional=False):
        if key not in self.doc:
            if optional:
                return None
            raise InputError(f'{self.where}: missing key {key!r}')
        value = self.doc[key]
        if value is None and optional:
            return None
        if kind == 'number':
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise InputError(f'{self.where}: {key} must be a finite number, got {value!r}')
            return float(value)
        if kind == 'vector':
            return self.vector(key, value, None)
        if not isinstance(value, kind):
            raise InputError(f'{self.where}: {key} has the wrong type ({type(value).__name__})')
        return value

    def vector(self, key, value, length):
        if not isinstance(value, list) or (length is not None and len(value) != length) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in value):
            raise InputError(f'{self.where}: {key} must be a list of {length or "some"} '
                             f'finite numbers, got {value!r}')
        return np.array(value, dtype=float)

    def vector_n(self, key, length, optional=False):
        value = self.doc.get(key)
        if value is None and optional:
            return None
        if key not in self.doc:
            raise InputError(f'{self.where}: missing key {key!r}')
        return self.vector(key, value, length)


def _positive(reader, key):
    value = reader.get(key, 'number')
    if value <= 0:
        raise InputError(f'{reader.where}: {key} must be positive (it weights the sensor), '
                         f'got {value}')
    return value


def _read_sensor(doc, where):
    r = _Reader(doc, where)
    name = r.get('name', str)
    r.where = f'{where} ({name})'
    joint = r.get('joint', str, optional=True)
    frame_doc = _Reader(r.get('nominal_frame', dict), f'{r.where}: nominal_frame')
    spec = SensorSpec(name=name, link=frame_doc.get('parent', str),
                      xyz=tuple(frame_doc.vector_n('xyz', 3)),
                      rpy=tuple(frame_doc.vector_n('rpy', 3)), joint=joint,
                      # Optional: calibrations written before the sign are all +1.
                      sign=parse_sign(doc, name, where))
    identifiable = r.get('identifiable', bool)
    s = SensorCalibration(spec=spec, identifiable=identifiable,
                          reason=r.get('reason', str, optional=True),
                          residual_rms=_positive(r, 'residual_rms'),
                          rank=int(r.get('rank', 'number')),
                          reading_range=r.vector_n('reading_range', 2, optional=True))
    if not identifiable:
        return s
    s.note = r.get('note', str, optional=True)
    s.compliance = r.vector_n('compliance', 6)
    s.bias = r.get('bias', 'number')
    s.bias_actual_frame = r.get('bias_actual_frame', 'number')
    s.crosstalk_percent = r.get('crosstalk_percent', 'number')
    values = [r.get(k, 'number') for k in _FRAME_KEYS]
    if values[0] <= 0:
        raise InputError(f'{r.where}: gamma must be positive, got {values[0]}')
    s.frame = ActualFrame(*values)
    std = r.get('std', dict, optional=True)
    if std is not None:
        std_r = _Reader(std, f'{r.where}: std')
        s.frame_std = np.array([std_r.get(k, 'number') for k in _FRAME_KEYS])
    s.axial_sensitivity = r.get('axial_sensitivity', 'number', optional=True)
    s.residual_rms_actual_frame = _positive(r, 'residual_rms_actual_frame')
    return s


def read_calibration(path):
    where = str(path)
    r = _Reader(load_yaml(path), where)
    if r.doc.get('format') != FORMAT:
        raise InputError(f'{where}: not a torque_calib_ros calibration (format is '
                         f'{r.doc.get("format")!r})')
    if r.doc.get('version') != VERSION:
        raise InputError(f'{where}: calibration version {r.doc.get("version")!r} is not '
                         f'supported (this build reads version {VERSION})')
    robot = _Reader(r.get('robot', dict), f'{where}: robot')
    sensors_doc = r.get('sensors', list)
    if not sensors_doc:
        raise InputError(f'{where}: no sensors')
    sensors = [_read_sensor(d, f'{where}: sensors[{k}]') for k, d in enumerate(sensors_doc)]
    names = [s.spec.name for s in sensors]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f'{where}: duplicate sensor names {dup}')
    model = r.get('model', str)
    if model not in MODELS:
        raise InputError(f'{where}: model must be {" or ".join(MODELS)}, got {model!r}')
    held_out = _Reader(r.get('held_out_force_rms', dict, optional=True) or {},
                       f'{where}: held_out_force_rms')
    return Calibration(
        model=model, robot_fingerprint=robot.get('urdf_sha256', str),
        base_frame=robot.get('base_frame', str), ee_frame=robot.get('ee_frame', str),
        gravity=r.vector_n('gravity', 3), link_gravity=r.get('link_gravity', bool),
        samples=int(r.get('samples', 'number')), sensors=sensors,
        created=str(r.get('created', str, optional=True) or ''),
        held_out_force_rms={str(k): held_out.get(k, 'number') for k in held_out.doc},
        link_inertia=read_link_inertia(r.doc, where),
        dynamics=read_dynamics(r.doc, where),
        goodness_of_fit=r.get('goodness_of_fit', dict, optional=True),
        locked_joints=_locked_joints(robot),
        excluded_samples=_excluded_samples(r))


def _locked_joints(robot):
    locked = _Reader(robot.get('locked_joints', dict, optional=True) or {},
                     f'{robot.where}: locked_joints')
    return {str(k): locked.get(k, 'number') for k in locked.doc}


def _excluded_samples(r):
    entries = r.get('excluded_samples', list, optional=True) or []
    out = []
    for k, doc in enumerate(entries):
        e = _Reader(doc, f'{r.where}: excluded_samples[{k}]')
        out.append({'row': int(e.get('row', 'number')), 'reason': e.get('reason', str)})
    return out
