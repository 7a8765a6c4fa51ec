"""
Link identification: the links' mass and CoM found with the sensors on a URDF that is off.

Truth: the bundled arm with the paper's Table 1 sensors, mount tilted 20 deg. The fit gets
a URDF whose masses are off 5-20 % and CoMs 5-20 mm (sim.urdf_errors).
"""
import dataclasses

from conftest import ARM_URDF, SENSORS
import numpy as np
import pytest

from torque_calib_ros.core.calibration.bilinear import weighted_sensor_fit
from torque_calib_ros.core.calibration.fit import fit_calibration, theoretical_loads
from torque_calib_ros.core.calibration.link_inertia import (_links_along, fit_links,
                                                            floored_noise, GravityRegressor,
                                                            identified_bodies, LinksAlong,
                                                            urdf_theta)
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import LoadModel, Robot
from torque_calib_ros.core.sensor_model.actual_frame import (actual_frame_from_compliance,
                                                             axial_sensitivity, axis_in_nominal)
from torque_calib_ros.core.sensor_model.calibration import DEFAULT_COM_PRIOR, DEFAULT_MASS_PRIOR
from torque_calib_ros.sim import truth
from torque_calib_ros.sim.urdf_errors import perturb_inertials
import yaml

GRAVITY = (0.0, -3.354072, -9.215237)
BAR = [(0.0, (0.0, 0.0, 0.0))] + [(0.5, c) for c in truth.CALIBRATION_BAR]
AXIAL_FREE = 1e-3   # m


def case(seed, loads=BAR, poses=100):
    text = ARM_URDF.read_text(encoding='utf-8')
    layout = load_layout(SENSORS)
    true_robot = Robot(text, GRAVITY)
    arm = truth.TruthArm(true_robot, true_robot.resolve_sensors(layout), truth.table1_sensors())
    rng = np.random.default_rng(seed)
    samples = truth.calibration_samples(arm, truth.random_positions(true_robot, poses, rng),
                                        loads, rng)
    wrong = Robot(perturb_inertials(text, rng), GRAVITY)
    return true_robot, wrong, layout, arm, samples, rng


def force_rms(robot, cal, arm, rng, count=200):
    positions = truth.random_positions(robot, count, rng)
    wrenches = truth.random_wrenches(count, rng, max_force=5.0)
    est = WrenchEstimator(robot, cal, frame='ee')
    errors = [est.estimate(q, arm.readings(q, wrench_ee=w, rng=rng)).wrench[:3] - w[:3]
              for q, w in zip(positions, wrenches)]
    return float(np.sqrt(np.mean(np.square(errors))))


def frame_errors(arm, cal):
    gains, angles = [], []
    for s, true in zip(cal.sensors, arm.sensors):
        if abs(axial_sensitivity(true.compliance)) > AXIAL_FREE:
            continue
        t = actual_frame_from_compliance(true.compliance)
        gains.append(abs(s.frame.gamma / t.gamma - 1.0))
        d = axis_in_nominal(t)[0] @ axis_in_nominal(s.frame)[0]
        angles.append(np.degrees(np.arccos(np.clip(d, -1.0, 1.0))))
    return max(gains), max(angles)


@pytest.fixture(scope='module')
def seed1():
    true_robot, wrong, layout, arm, samples, rng = case(1)
    return {'true_robot': true_robot, 'wrong': wrong, 'layout': layout, 'arm': arm,
            'samples': samples, 'rng': rng,
            'truth': fit_calibration(true_robot, layout, samples, link_inertia='urdf'),
            'urdf': fit_calibration(wrong, layout, samples, link_inertia='urdf'),
            'identified': fit_calibration(wrong, layout, samples)}


def test_regressor_reproduces_the_urdf_loads(seed1):
    model = LoadModel(seed1['wrong'], seed1['layout'])
    bodies = identified_bodies(model)
    regressor = GravityRegressor.build(model, seed1['samples'], bodies)
    loads = regressor.loads(urdf_theta(model.model, bodies), seed1['wrong'].gravity)
    oracle = theoretical_loads(model, seed1['samples'])
    np.testing.assert_allclose(loads, oracle, atol=1e-9 * np.abs(oracle).max())


def test_compiled_regressor_is_the_readable_one(seed1):
    """
    The compiled regressor against numpy's form: to the rounding of one product.

    On this project's machines it has numpy's very bits (the fused multiply-adds of
    OpenBLAS's kernel), which keeps the fit's numbers as they were: the joint fit moves by
    5e-8 with any rounding of the regressor. A BLAS with other kernels rounds otherwise, so
    the test asks for 1e-14, not for the bits.
    """
    model = LoadModel(seed1['wrong'], seed1['layout'])
    regressor = GravityRegressor.build(model, seed1['samples'], identified_bodies(model))
    rng = np.random.default_rng(4)
    carries = regressor.carries * (rng.uniform(size=regressor.carries.shape) > 0.3)
    frames = (regressor.sensor_rot, regressor.sensor_pos, regressor.body_rot,
              regressor.body_pos)
    for g in (seed1['wrong'].gravity, rng.normal(size=3), np.eye(3)[1]):
        for c in (regressor.carries, carries):
            readable = np.empty((len(regressor),) + LinksAlong(regressor, g).shape[1:])
            _links_along(*frames, c, g, readable)
            compiled = dataclasses.replace(regressor, carries=c).links_along(g)
            np.testing.assert_allclose(compiled, readable, rtol=1e-14,
                                       atol=1e-14 * np.abs(readable).max())
    lazy = LinksAlong(regressor, g)
    whole = regressor.links_along(g)
    seen = 0
    for block, rows in lazy.blocks(7):
        assert np.array_equal(rows, whole[block])
        seen += len(rows)
    assert seen == len(whole)


def test_joint_fit_on_normal_sums_is_the_samples_optimum(seed1):
    """The fit on normal sums gives eq. 8 on the samples' loads at its answer, and residuals."""
    model = LoadModel(seed1['wrong'], seed1['layout'])
    samples = seed1['samples']
    regressor = GravityRegressor.build(model, samples, identified_bodies(model))
    fit, _ = fit_links(model, regressor, samples, samples.noise, DEFAULT_MASS_PRIOR,
                       DEFAULT_COM_PRIOR)
    assert fit.converged
    gravity = seed1['wrong'].gravity
    links = regressor.links_along(gravity)
    loads = regressor.external_loads(gravity) + links @ fit.phi
    weights = 1.0 / floored_noise(samples.noise, samples.readings)**2
    for i in range(loads.shape[1]):
        beta, _ = weighted_sensor_fit(loads[:, i], samples.readings[:, i], weights[:, i])
        np.testing.assert_allclose(beta[:6], fit.compliance[i], rtol=1e-9,
                                   atol=1e-9 * np.abs(beta[:6]).max())
        assert fit.bias[i] == pytest.approx(beta[6], rel=1e-9, abs=1e-9)
        residual = samples.readings[:, i] - loads[:, i] @ beta[:6] - beta[6]
        np.testing.assert_allclose(fit.residual[:, i], residual, rtol=0,
                                   atol=1e-9 * np.abs(samples.readings[:, i]).max())


def test_link_masses_and_coms_are_recovered(seed1):
    cal, model = seed1['identified'], seed1['true_robot'].model
    assert cal.link_inertia.source == 'identified'
    by_link = {k.link: k for k in cal.link_inertia.links}
    for link in ('upper_arm_link', 'forearm_link', 'wrist_3_link'):
        k = by_link[link]
        true = model.inertias[model.getJointId(k.joint)]
        assert abs(k.urdf_mass / true.mass - 1.0) >= 0.05   # the URDF really was off
        assert k.mass == pytest.approx(true.mass, rel=0.02), link
        assert abs(k.mass - true.mass) < 4 * k.mass_std, link
        assert np.linalg.norm(k.com - true.lever) < 0.004, link


def test_sensors_are_recovered_as_with_the_true_urdf(seed1):
    rng = np.random.default_rng(99)
    arm = seed1['arm']
    reference = force_rms(seed1['true_robot'], seed1['truth'], arm, rng)
    rng = np.random.default_rng(99)
    identified = force_rms(seed1['wrong'], seed1['identified'], arm, rng)
    rng = np.random.default_rng(99)
    kept = force_rms(seed1['wrong'], seed1['urdf'], arm, rng)
    assert identified < 1.25 * reference
    assert kept > 5 * reference   # the wrong inertials really hurt
    gain, angle = frame_errors(arm, seed1['identified'])
    assert gain < 0.01 and angle < 0.5


@pytest.mark.slow
@pytest.mark.parametrize('seed', [2, 3, 4])
def test_recovery_holds_over_seeds(seed):
    true_robot, wrong, layout, arm, samples, _ = case(seed)
    reference = force_rms(true_robot, fit_calibration(true_robot, layout, samples,
                                                      link_inertia='urdf'),
                          arm, np.random.default_rng(seed))
    cal = fit_calibration(wrong, layout, samples)
    assert force_rms(wrong, cal, arm, np.random.default_rng(seed)) < 1.25 * reference
    gain, angle = frame_errors(arm, cal)
    assert gain < 0.01 and angle < 0.5


def test_unseen_and_traded_directions_are_reported(seed1):
    weak = seed1['identified'].link_inertia.weak
    harmless = [w for w in weak if not w.traded_with]
    traded = [w for w in weak if w.traded_with]
    # The shoulder link rides on the base sensor only: with its axis fixed in the link, its
    # weight is a constant load there, absorbed by that sensor's bias.
    assert harmless and all(c.startswith('shoulder_link') for c in harmless[0].components)
    assert 'harmless' in harmless[0].text()
    assert traded and all(w.information < 1.0 for w in traded)
    assert 'trades against the compliance of' in traded[0].text()
    assert 'third point' in traded[0].text() and 'tighten the prior' in traded[0].text()


def test_a_tight_prior_keeps_the_urdf_values(seed1):
    cal = fit_calibration(seed1['wrong'], seed1['layout'], seed1['samples'],
                          mass_prior=1e-4, com_prior=1e-5)
    for k in cal.link_inertia.links:
        assert k.mass == pytest.approx(k.urdf_mass, rel=1e-3)
        assert np.linalg.norm(k.com - k.urdf_com) < 1e-4
    # ... and the default prior lets the data move them.
    moved = [abs(k.mass / k.urdf_mass - 1) for k in seed1['identified'].link_inertia.links]
    assert max(moved) > 0.05


@pytest.mark.parametrize('kept, note', [
    ('no load', 'these samples have the weight at 0 points'),
    ('one point', 'these samples have the weight at 1 point'),
    ('no unloaded', 'these samples have no unloaded samples'),
])
def test_too_little_load_variety_falls_back_to_the_urdf(seed1, kept, note):
    samples = seed1['samples']
    index = {'no load': samples.load_kg == 0, 'one point': samples.load_com[:, 0] < 0.05,
             'no unloaded': samples.load_kg > 0}[kept]
    subset = samples.subset(index)
    cal = fit_calibration(seed1['wrong'], seed1['layout'], subset)
    urdf = fit_calibration(seed1['wrong'], seed1['layout'], subset, link_inertia='urdf')
    assert cal.link_inertia.source == 'urdf' and note in cal.link_inertia.note
    assert cal.link_inertials is None
    for a, b in zip(cal.sensors, urdf.sensors):   # exactly the URDF fit, not a worse one
        assert a.identifiable == b.identifiable
        if a.identifiable:
            np.testing.assert_array_equal(a.compliance, b.compliance)


def test_identified_links_are_written_and_used_by_the_estimator(seed1, tmp_path):
    cal = seed1['identified']
    path = tmp_path / 'cal.yaml'
    write_calibration(path, cal)
    back = read_calibration(path)
    assert back.link_inertia.source == 'identified'
    for a, b in zip(cal.link_inertia.links, back.link_inertia.links):
        assert (a.link, a.joint) == (b.link, b.joint)
        assert b.mass == a.mass and b.urdf_mass == a.urdf_mass
        np.testing.assert_array_equal(b.com, a.com)
        np.testing.assert_array_equal(b.com_std, a.com_std)
    assert [w.text() for w in back.link_inertia.weak] == [w.text() for w in cal.link_inertia.weak]
    q, z = seed1['samples'].positions[5], seed1['samples'].readings[5]
    a = WrenchEstimator(seed1['wrong'], cal).estimate(q, z).wrench
    b = WrenchEstimator(seed1['wrong'], back).estimate(q, z).wrench
    np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)
    urdf_only = dataclasses.replace(back, link_inertia=None)
    c = WrenchEstimator(seed1['wrong'], urdf_only).estimate(q, z).wrench
    assert np.linalg.norm(c[:3] - a[:3]) > 0.05   # the identified links are what it used


@pytest.mark.parametrize('mass, com, message', [
    (0.0, 0.02, r'mass prior must be in \(0, 1\]'),
    (float('nan'), 0.02, 'mass prior must be'),
    (0.2, -0.01, r'CoM prior must be in \(0, 0.5\] m'),
])
def test_bad_prior_widths_are_refused(seed1, mass, com, message):
    with pytest.raises(InputError, match=message):
        fit_calibration(seed1['wrong'], seed1['layout'], seed1['samples'], mass_prior=mass,
                        com_prior=com)


def test_unknown_link_inertia_mode_is_refused(seed1):
    with pytest.raises(InputError, match='link inertia must be identify or urdf'):
        fit_calibration(seed1['wrong'], seed1['layout'], seed1['samples'], link_inertia='cad')


def test_a_calibration_without_link_sections_uses_the_urdf(seed1, tmp_path):
    path = tmp_path / 'old.yaml'
    write_calibration(path, seed1['urdf'])
    text = path.read_text()
    assert 'link_inertials: []' in text
    start, end = text.index('link_inertia:'), text.index('sensors:')
    path.write_text(text[:start] + text[end:])   # as written before link identification
    back = read_calibration(path)
    assert back.link_inertia is None and back.link_inertials is None
    assert back.locked_joints == {}


@pytest.mark.parametrize('edit, message', [
    (lambda d: d['link_inertials'][0]['identified'].update(mass=-1.0),
     r'link_inertials\[0\] \(shoulder_link\): identified mass must be positive'),
    (lambda d: d['link_inertials'][1]['identified'].update(com=[0.0, 0.1]),
     'identified: com must be a list of 3 finite numbers'),
    (lambda d: d['link_inertia'].update(source='cad'),
     'link_inertia source must be identified or urdf'),
    (lambda d: d.update(link_inertials=[]),
     'link_inertia source is identified but link_inertials is empty'),
])
def test_malformed_link_sections_are_named(seed1, tmp_path, edit, message):
    path = tmp_path / 'cal.yaml'
    write_calibration(path, seed1['identified'])
    doc = yaml.safe_load(path.read_text())
    edit(doc)
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(InputError, match=message):
        read_calibration(path)
