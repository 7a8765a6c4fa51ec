"""
The calibration YAML's `dynamics` section: an identification of the arm from a run moving.

Optional on reading (a calibration without it uses the URDF's or the static fit's
inertials, with no offsets or friction). A body whose parameters are not physically
consistent (pseudo-inertia not positive definite: a negative mass, or an inertia that
breaks the triangle inequalities) is refused with the body named: no identification writes
one, so it was edited.
"""
import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.link_inertia_file import (expect_mapping, expect_names,
                                                           finite_number, finite_vector)
from torque_calib_ros.core.sensor_model.dynamics_model import (BodyInertial, DynamicsModel,
                                                               PARAMETER_NAMES, pseudo_inertia,
                                                               SensorTerms, TERMS)


def _floats(values):
    return [float(v) for v in values]


def dynamics_document(dynamics):
    """Return the top-level entry for a DynamicsModel (none for None)."""
    if dynamics is None:
        return {}
    return {'dynamics': {
        'source': 'identified',
        'terms': list(dynamics.terms),
        'note': dynamics.note,
        # Written with --force: what the run did not excite (the estimate is not to be trusted
        # beyond what it did).
        'warnings': list(dynamics.warnings),
        'data': dynamics.data,
        'report': dynamics.report,
        'held_out_force_rms': {k: float(v) for k, v in dynamics.held_out_force_rms.items()},
        'friction_velocity': float(dynamics.friction_velocity),
        'parameters': list(PARAMETER_NAMES),
        'undetermined': list(dynamics.weak),
        'bodies': [{'joint': b.joint, 'link': b.link, 'identified': _floats(b.parameters),
                    'urdf': _floats(b.urdf)} for b in dynamics.bodies],
        'sensor_terms': {name: {'offset': float(t.offset), 'viscous': float(t.viscous),
                                'coulomb': float(t.coulomb)}
                         for name, t in dynamics.sensors.items()},
    }}


def _parameters(doc, key, where):
    return finite_vector(doc, key, len(PARAMETER_NAMES), where,
                         f' ({", ".join(PARAMETER_NAMES)})')


def _read_body(doc, where):
    doc = expect_mapping(doc, where)
    expect_names(doc, ('joint', 'link'), where)
    where = f'{where} ({doc["link"]})'
    body = BodyInertial(joint=doc['joint'], link=doc['link'],
                        parameters=_parameters(doc, 'identified', where),
                        urdf=_parameters(doc, 'urdf', where))
    if np.linalg.eigvalsh(pseudo_inertia(body.parameters)).min() <= 0.0:
        raise InputError(f'{where}: identified inertial parameters are not physically '
                         'consistent (pseudo-inertia not positive definite): the file was '
                         'edited; identify again')
    return body


def read_dynamics(doc, where):
    """Read a calibration document's dynamics section; None when it has none."""
    if 'dynamics' not in doc or doc['dynamics'] is None:
        return None
    where = f'{where}: dynamics'
    section = expect_mapping(doc['dynamics'], where)
    terms = section.get('terms')
    if not isinstance(terms, list) or not set(terms) <= set(TERMS):
        raise InputError(f'{where}: terms must be a list of {", ".join(TERMS)}, got {terms!r}')
    bodies = section.get('bodies') or []
    if not isinstance(bodies, list):
        raise InputError(f'{where}: bodies must be a list')
    sensors = {}
    terms_doc = expect_mapping(section.get('sensor_terms') or {}, f'{where}: sensor_terms')
    for name, t in terms_doc.items():
        t = expect_mapping(t, f'{where}: sensor_terms: {name}')
        sensors[str(name)] = SensorTerms(*(finite_number(t, k, f'{where}: sensor_terms: {name}')
                                           for k in ('offset', 'viscous', 'coulomb')))
    width = finite_number(section, 'friction_velocity', where)
    if width <= 0:
        raise InputError(f'{where}: friction_velocity must be positive, got {width}')
    held = expect_mapping(section.get('held_out_force_rms') or {}, f'{where}: held_out_force_rms')
    return DynamicsModel(
        terms=list(terms),
        bodies=[_read_body(b, f'{where}: bodies[{k}]') for k, b in enumerate(bodies)],
        sensors=sensors, data=section.get('data') or {},
        held_out_force_rms={str(k): finite_number(held, k, f'{where}: held_out_force_rms')
                            for k in held},
        friction_velocity=width, weak=[str(w) for w in section.get('undetermined') or []],
        note=section.get('note'), warnings=[str(w) for w in section.get('warnings') or []],
        report=expect_mapping(section.get('report') or {}, f'{where}: report'))
