"""
The calibration YAML's link sections, written and read back.

`link_inertia` says where the links' weight came from; `link_inertials` lists per link the
URDF and identified mass and CoM, with standard errors.

Both are optional on reading: a calibration without them uses the URDF's inertials.
"""
import math

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.sensor_model.calibration import LinkInertia, LinkInertial, WeakDirection


def _floats(values):
    return [float(v) for v in values]


def link_inertia_document(inertia):
    """Return the two top-level entries for a LinkInertia (none for None: the URDF's)."""
    if inertia is None:
        return {}
    return {
        'link_inertia': {
            'source': inertia.source, 'note': inertia.note,
            'prior': {'mass_relative': float(inertia.mass_prior),
                      'com': float(inertia.com_prior)},
            'undetermined': [{'parameters': w.components, 'information': float(w.information),
                              'traded_with': w.traded_with, 'text': w.text()}
                             for w in inertia.weak]},
        'link_inertials': [
            {'link': k.link, 'joint': k.joint,
             'urdf': {'mass': float(k.urdf_mass), 'com': _floats(k.urdf_com)},
             'identified': {'mass': float(k.mass), 'com': _floats(k.com)},
             'std': {'mass': float(k.mass_std), 'com': _floats(k.com_std)}}
            for k in inertia.links],
    }


def expect_mapping(value, where):
    if not isinstance(value, dict):
        raise InputError(f'{where}: expected a mapping, got {value!r}')
    return value


def finite_number(doc, key, where):
    value = doc.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f'{where}: {key} must be a finite number, got {value!r}')
    return float(value)


def finite_vector(doc, key, length, where, what=''):
    """Return doc[key] as an array when it is a list of `length` finite numbers, else raise."""
    value = doc.get(key)
    if not isinstance(value, list) or len(value) != length or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in value):
        raise InputError(f'{where}: {key} must be a list of {length} finite numbers{what}, '
                         f'got {value!r}')
    return np.array(value, dtype=float)


def expect_names(doc, keys, where):
    """Raise InputError unless each of `keys` of doc is a name (a string)."""
    for key in keys:
        if not isinstance(doc.get(key), str):
            raise InputError(f'{where}: {key} must be a name, got {doc.get(key)!r}')


def _read_link(doc, where):
    doc = expect_mapping(doc, where)
    expect_names(doc, ('link', 'joint'), where)
    where = f'{where} ({doc["link"]})'
    parts = {k: expect_mapping(doc.get(k), f'{where}: {k}')
             for k in ('urdf', 'identified', 'std')}
    mass = finite_number(parts['identified'], 'mass', f'{where}: identified')
    if mass <= 0:
        raise InputError(f'{where}: identified mass must be positive, got {mass}')
    return LinkInertial(
        link=doc['link'], joint=doc['joint'],
        urdf_mass=finite_number(parts['urdf'], 'mass', f'{where}: urdf'),
        urdf_com=finite_vector(parts['urdf'], 'com', 3, f'{where}: urdf'), mass=mass,
        com=finite_vector(parts['identified'], 'com', 3, f'{where}: identified'),
        mass_std=finite_number(parts['std'], 'mass', f'{where}: std'),
        com_std=finite_vector(parts['std'], 'com', 3, f'{where}: std'))


def read_link_inertia(doc, where):
    """Read the link sections of a calibration document; None when it has none."""
    if 'link_inertia' not in doc:
        return None
    section = expect_mapping(doc['link_inertia'], f'{where}: link_inertia')
    source = section.get('source')
    if source not in ('identified', 'urdf'):
        raise InputError(f'{where}: link_inertia source must be identified or urdf, '
                         f'got {source!r}')
    prior = expect_mapping(section.get('prior'), f'{where}: link_inertia: prior')
    links = doc.get('link_inertials') or []
    if not isinstance(links, list):
        raise InputError(f'{where}: link_inertials must be a list')
    if source == 'identified' and not links:
        raise InputError(f'{where}: link_inertia source is identified but link_inertials '
                         'is empty')
    weak = [WeakDirection(list(w.get('parameters') or []), float(w.get('information') or 0.0),
                          list(w.get('traded_with') or []))
            for w in section.get('undetermined') or [] if isinstance(w, dict)]
    return LinkInertia(
        source=source, note=section.get('note'),
        mass_prior=finite_number(prior, 'mass_relative', f'{where}: link_inertia: prior'),
        com_prior=finite_number(prior, 'com', f'{where}: link_inertia: prior'),
        links=[_read_link(d, f'{where}: link_inertials[{k}]') for k, d in enumerate(links)],
        weak=weak)
