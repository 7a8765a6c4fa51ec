"""
A URDF as a vendor ships it: the same robot with its link masses and centres of mass off.

For experiments and tests of link identification: the truth model keeps the exact URDF,
the calibration gets this one.
"""
import xml.etree.ElementTree as ElementTree

import numpy as np


def perturb_inertials(urdf_xml, rng, mass_error=(0.05, 0.20), com_error=(0.005, 0.020),
                      inertia_error=None):
    """
    Scale every link mass by 1 +- U(mass_error) and move its CoM by U(com_error) [m].

    With inertia_error (lo, hi) each rotational inertia is scaled by 1 +- U(inertia_error)
    as a whole (so it stays a valid inertia). The signs and the directions of the CoM shifts
    are random; links without an <inertial> stay as they are. Returns the URDF text.
    """
    root = ElementTree.fromstring(urdf_xml)
    for inertial in root.iter('inertial'):
        mass = inertial.find('mass')
        if mass is not None:
            factor = 1.0 + rng.choice([-1.0, 1.0]) * rng.uniform(*mass_error)
            mass.set('value', repr(float(mass.get('value')) * float(factor)))
        inertia = inertial.find('inertia')
        if inertia_error is not None and inertia is not None:
            factor = 1.0 + rng.choice([-1.0, 1.0]) * rng.uniform(*inertia_error)
            for key, value in inertia.attrib.items():
                inertia.set(key, repr(float(value) * float(factor)))
        origin = inertial.find('origin')
        if origin is None:
            origin = ElementTree.SubElement(inertial, 'origin', xyz='0 0 0', rpy='0 0 0')
        direction = rng.normal(size=3)
        shift = direction / np.linalg.norm(direction) * rng.uniform(*com_error)
        xyz = np.array([float(v) for v in origin.get('xyz', '0 0 0').split()]) + shift
        origin.set('xyz', ' '.join(repr(float(v)) for v in xyz))
    return ElementTree.tostring(root, encoding='unicode')
