"""
Dynamic identification (issue 20): the arm's inertials, offsets and friction from a run.

The simulated arm is the truth: its URDF, offsets of 2 N m on every sensor and friction on
every joint. The identification gets a URDF whose masses, CoMs and inertias are 20 % off,
and is judged on another run, against what the true model gives on it.
"""
from dataclasses import replace
import pathlib
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.files.calibration_file import read_calibration, write_calibration
from torque_calib_ros.core.identification.dynamics_fit import log_cholesky, parameters_of
from torque_calib_ros.core.identification.model_terms import identify_dynamics, Run
from torque_calib_ros.core.identification.regressor import ReadingRegressor
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.sensor_model.dynamics_model import (DynamicsModel, pseudo_inertia,
                                                               SensorTerms)
from torque_calib_ros.sim import motion, truth
from torque_calib_ros.sim.routine import mount_gravity
from torque_calib_ros.sim.urdf_errors import perturb_inertials
from torque_calib_ros.tools.arguments import robot_and_layout

ROOT = pathlib.Path(__file__).resolve().parents[1]
URDF = ROOT / 'urdf' / 'arm6.urdf'
SENSORS = ROOT / 'config' / 'sensors.yaml'
GRAVITY = tuple(mount_gravity(20.0))
RATE = 500.0
OFFSET_NM, VISCOUS_NM, COULOMB_NM = 2.0, 0.3, 0.5


class Arm:
    """The true arm, the URDF a user has of it, and runs of it moving."""

    def __init__(self, offsets=True, wrong_urdf=True):
        self.robot, layout = robot_and_layout(str(URDF), str(SENSORS), GRAVITY)
        self.layout = self.robot.resolve_sensors(layout)
        self.arm = truth.TruthArm(self.robot, self.layout, truth.table1_sensors())
        if offsets:
            self.arm.joint_terms(OFFSET_NM, VISCOUS_NM, COULOMB_NM, np.random.default_rng(0))
        text = URDF.read_text()
        if wrong_urdf:
            text = perturb_inertials(text, np.random.default_rng(5), (0.2, 0.2), (0.02, 0.02),
                                     (0.2, 0.2))
        self.user_robot = Robot(text, gravity=GRAVITY)
        # The sensors as a perfect static fit would give them, on the user's URDF.
        self.calibration = replace(self.arm.oracle_calibration(),
                                   robot_fingerprint=self.user_robot.fingerprint)

    def run(self, seconds, seed, peak_speed=0.8):
        """Sinusoids of three frequencies on every joint: an excitation of the arm."""
        rng = np.random.default_rng(seed)
        stamps = np.arange(int(seconds * RATE)) / RATE
        parts = [motion.sinusoids(self.robot, stamps, peak_speed, rng, frequency=f)
                 for f in (0.2, 0.45, 0.7)]
        q = parts[0][0] + sum(p[0] - p[0].mean(axis=0) for p in parts[1:])
        v, a = sum(p[1] for p in parts), sum(p[2] for p in parts)
        z = np.array([self.arm.readings(qq, rng=rng, velocities=vv, accelerations=aa)
                      for qq, vv, aa in zip(q, v, a)])
        return Run(q, v, a, z)

    def true_model(self):
        """Return the oracle calibration with the true offsets and friction (true URDF)."""
        names = [s.name for s in self.layout.sensors]
        terms = {n: SensorTerms(o, vv, c) for n, o, vv, c in zip(
            names, self.arm.offset, self.arm.viscous, self.arm.coulomb)}
        dynamics = DynamicsModel(['offsets', 'friction'], [], terms, {}, {},
                                 friction_velocity=truth.TRUE_FRICTION_VELOCITY)
        return replace(self.arm.oracle_calibration(), dynamics=dynamics)


def phantom(robot, calibration, run):
    est = WrenchEstimator(robot, calibration, dynamics='full').estimate_many(
        run.positions, run.readings, velocities=run.velocities,
        accelerations=run.accelerations)
    return force_rms(est.wrench[:, :3])


@pytest.fixture(scope='module')
def identified():
    arm = Arm()
    result = identify_dynamics(arm.user_robot, arm.calibration, arm.run(12.0, seed=2))
    return arm, result, arm.run(4.0, seed=3)


def test_the_fits_on_a_process_per_core_are_the_fits_in_one():
    """forked() changes where a fit runs, never what it gives: the same bits either way."""
    from torque_calib_ros.core import forked
    from torque_calib_ros.core.identification import model_terms
    arm = Arm()
    fitter = model_terms._Fitter(arm.user_robot, arm.calibration, arm.run(3.0, seed=6))
    n = len(fitter.run)
    jobs = [(('inertia',), slice(0, n // 2), 0.02),
            (('inertia', 'offsets', 'friction'), slice(n // 4, n), 0.01),
            (('inertia', 'friction'), slice(0, n), 0.05)]
    width, rows = fitter.width, fitter.a.copy()
    pooled = list(forked.forked(fitter.fit_job, jobs, workers=2))
    # Fitted in other processes: this one's fitter is as it was, its Coulomb columns too.
    assert fitter.width == width and np.array_equal(fitter.a, rows)
    assert forked._WORK is None
    alone = list(forked.forked(fitter.fit_job, jobs))
    for a, b in zip(pooled, alone):
        assert a.name == b.name
        assert np.array_equal(np.concatenate([x.parameters for x in a.bodies]),
                              np.concatenate([x.parameters for x in b.bodies]))
        assert [vars(t) for t in a.sensors.values()] == [vars(t) for t in b.sensors.values()]


def test_a_fit_that_runs_out_of_evaluations_says_so(identified, monkeypatch):
    """A fit stopped at its evaluation limit is written with a warning, not as an optimum."""
    from torque_calib_ros.core.identification import dynamics_fit, model_terms
    arm, result, _ = identified
    # On the simulated arm the chosen terms' fit converges: nothing to say.
    assert result.improved and result.dynamics.warnings == []
    assert not any('evaluations' in line for line in result.lines)
    fitter = model_terms._Fitter(arm.user_robot, arm.calibration, arm.run(3.0, seed=6))
    terms, width = result.dynamics.terms, result.dynamics.friction_velocity
    assert fitter.fit(terms, slice(0, len(fitter.run)), width).warnings == []
    monkeypatch.setattr(dynamics_fit, 'MAX_EVALUATIONS', 3)
    cut = fitter.fit(terms, slice(0, len(fitter.run)), width)
    assert cut.warnings == [dynamics_fit.NOT_CONVERGED]
    assert cut.warnings[0].startswith('the fit stopped at its limit of')


def test_log_cholesky_is_the_inverse_of_pinocchios_map():
    rng = np.random.default_rng(0)
    robot = Robot(URDF.read_text())
    bodies = [robot.model.inertias[j].toDynamicParameters() for j in range(1, robot.model.njoints)]
    for _ in range(20):
        # A random solid: positive second moments along random axes (consistent by make).
        mass, com = rng.uniform(0.1, 10.0), rng.normal(scale=0.1, size=3)
        axes = pin.Quaternion(rng.normal(size=4) / 2.0).normalized().matrix()
        spread = mass * axes @ np.diag(rng.uniform(0.01, 0.2, 3)**2) @ axes.T
        inertia = np.trace(spread) * np.eye(3) - spread
        bodies.append(pin.Inertia(mass, com, inertia).toDynamicParameters())
    for p in bodies:
        theta = log_cholesky(p)
        back, jac = parameters_of(theta)
        assert np.allclose(back, p, rtol=1e-10, atol=1e-12)
        step = 1e-7 * rng.normal(size=10)
        assert np.allclose(parameters_of(theta + step)[0] - back, jac @ step, atol=1e-11)


def test_the_linear_terms_are_solved_exactly_even_when_the_run_leaves_some_undetermined():
    """Variable projection: l(pi) is the least-squares (minimum-norm) l, the rest the residual."""
    from torque_calib_ros.core.identification.dynamics_fit import LinearTerms
    rng = np.random.default_rng(7)
    r_pi, r = rng.normal(size=(30, 20)), rng.normal(size=30)
    r_lin = rng.normal(size=(30, 4))
    r_lin[:, 1] = 0.0                 # a friction term of a joint that never moved
    r_lin[:, 3] = 2.0 * r_lin[:, 2]   # two terms the run cannot tell apart
    linear = LinearTerms(r_pi, r_lin, r)
    for _ in range(3):
        pi = rng.normal(size=20)
        terms = linear.solve(pi)
        best = np.linalg.lstsq(r_lin, r - r_pi @ pi, rcond=None)[0]
        assert np.allclose(terms, best, atol=1e-12)
        assert np.isclose(np.linalg.norm(linear.rows @ pi - linear.target),
                          np.linalg.norm(r_pi @ pi + r_lin @ terms - r), rtol=1e-12)
    # No linear terms (inertia alone): the data rows are all that is left.
    alone = LinearTerms(r_pi, np.zeros((30, 0)), r)
    assert alone.solve(pi).shape == (0,)
    assert np.isclose(np.linalg.norm(alone.rows @ pi - alone.target),
                      np.linalg.norm(r_pi @ pi - r), rtol=1e-12)


def test_the_regressor_is_the_estimators_load_model():
    """A x with the true parameters is the readings the truth arm gives, to 1e-9."""
    arm = Arm(wrong_urdf=False)
    arm.arm.coulomb[:] = 0.0          # the truth's Coulomb step is sharper than the model's
    estimator = WrenchEstimator(arm.robot, arm.calibration, dynamics='full')
    regressor = ReadingRegressor(estimator)
    rng = np.random.default_rng(1)
    n = 20
    q = truth.random_positions(arm.robot, n, rng)
    v, a = rng.normal(size=q.shape), rng.normal(size=q.shape)
    z = np.array([arm.arm.readings(qq, velocities=vv, accelerations=aa)
                  for qq, vv, aa in zip(q, v, a)])
    rows, y = regressor.rows(q, v, a, z)
    c = regressor.columns
    x = np.zeros(regressor.size)
    x[c.inertial] = regressor.urdf
    x[c.offsets] = arm.arm.offset
    x[c.viscous] = arm.arm.viscous[c.friction_sensors]
    assert len(c.bodies) == 6
    assert np.max(np.abs(rows @ x - y)) < 1e-9 * np.max(np.abs(y))


def test_identification_brings_the_phantom_within_1_25x_of_the_true_model(identified):
    arm, result, validation = identified
    assert result.improved
    assert result.dynamics.terms == ['inertia', 'offsets', 'friction']
    true = phantom(arm.robot, arm.true_model(), validation)
    urdf = phantom(arm.user_robot, arm.calibration, validation)
    ident = phantom(arm.user_robot, result.calibration, validation)
    print(f'phantom on another run: URDF {urdf:.3f} N, identified {ident:.3f} N, '
          f'true model {true:.3f} N')
    assert ident <= 1.25 * true
    assert urdf > 20 * ident
    held = result.dynamics.held_out_force_rms
    assert held[result.dynamics.name] < 0.1 * held['urdf']


def test_every_identified_body_is_physically_consistent(identified):
    _, result, _ = identified
    assert len(result.dynamics.bodies) == 6
    for body in result.dynamics.bodies:
        assert np.linalg.eigvalsh(pseudo_inertia(body.parameters)).min() > 0.0
        assert body.mass > 0.0


def test_identified_offsets_are_the_arms(identified):
    arm, result, _ = identified
    gain = np.linalg.norm(arm.arm.compliance[:, 3:], axis=1)
    found = np.array([result.dynamics.sensors[s.name].offset for s in arm.layout.sensors])
    assert np.max(np.abs(found - arm.arm.offset) / gain) < 0.1      # N m, of 2 N m


def test_the_file_keeps_the_identification(identified, tmp_path):
    arm, result, validation = identified
    path = tmp_path / 'dyn.yaml'
    write_calibration(path, result.calibration)
    back = read_calibration(path)
    for a, b in zip(back.dynamics.bodies, result.dynamics.bodies):
        assert np.allclose(a.parameters, b.parameters, rtol=1e-15)
    assert back.dynamics.held_out_force_rms == result.dynamics.held_out_force_rms
    first = WrenchEstimator(arm.user_robot, back, dynamics='full').estimate_many(
        validation.positions, validation.readings, velocities=validation.velocities,
        accelerations=validation.accelerations).wrench
    second = WrenchEstimator(arm.user_robot, result.calibration, dynamics='full').estimate_many(
        validation.positions, validation.readings, velocities=validation.velocities,
        accelerations=validation.accelerations).wrench
    assert np.max(np.abs(first - second)) < 1e-9


def test_an_edited_inconsistent_body_is_refused(identified, tmp_path):
    _, result, _ = identified
    path = tmp_path / 'dyn.yaml'
    write_calibration(path, result.calibration)
    text = path.read_text()
    link = result.dynamics.bodies[2].link
    mass = result.dynamics.bodies[2].parameters[0]
    assert repr(float(mass)) in text
    path.write_text(text.replace(repr(float(mass)), repr(-float(mass)), 1))
    with pytest.raises(InputError, match=f'{link}.*not physically consistent'):
        read_calibration(path)


def test_per_sample_estimate_equals_the_batch_form_with_friction(identified):
    """The reference (estimate) and its fast form (estimate_many) take the friction out alike."""
    arm, result, validation = identified
    estimator = WrenchEstimator(arm.user_robot, result.calibration, dynamics='full')
    assert estimator.terms.has_friction
    rows = slice(0, 2000, 97)
    many = estimator.estimate_many(validation.positions[rows], validation.readings[rows],
                                   velocities=validation.velocities[rows],
                                   accelerations=validation.accelerations[rows]).wrench
    one = np.array([estimator.estimate(q, z, velocities=v, accelerations=a).wrench
                    for q, z, v, a in zip(validation.positions[rows], validation.readings[rows],
                                          validation.velocities[rows],
                                          validation.accelerations[rows])])
    assert np.max(np.abs(many - one)) < 1e-9


def test_a_still_run_is_refused():
    arm = Arm(offsets=False)
    q = np.tile(truth.random_positions(arm.robot, 1, np.random.default_rng(0)), (200, 1))
    z = np.array([arm.arm.readings(qq) for qq in q])
    with pytest.raises(InputError, match='does not move'):
        identify_dynamics(arm.user_robot, arm.calibration, Run(q, 0 * q, 0 * q, z))


def _cli(*args):
    return subprocess.run([sys.executable, '-m', 'torque_calib_ros', *args],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)


def test_identify_command_end_to_end(tmp_path):
    """Simulate, fit on the user's URDF, identify on a run and estimate on another run."""
    g = ','.join(repr(float(x)) for x in GRAVITY)
    wrong = tmp_path / 'vendor.urdf'
    wrong.write_text(perturb_inertials(URDF.read_text(), np.random.default_rng(5), (0.2, 0.2),
                                       (0.02, 0.02), (0.2, 0.2)))
    common = ['--sensors', str(SENSORS), f'--gravity={g}']
    sim = ['simulate', '--urdf', str(URDF), *common]
    terms = ['--offset-nm', '2', '--viscous-nm', '0.3', '--coulomb-nm', '0.5', '--max-force',
             '0', '--rate', '500', '--peak-speed', '1.5']
    for args in ([*sim, '--kind', 'calibration', '--out', str(tmp_path / 'cal.csv')],
                 ['fit', '--urdf', str(wrong), *common, '--samples', str(tmp_path / 'cal.csv'),
                  '--out', str(tmp_path / 'cal.yaml')],
                 [*sim, '--kind', 'motion', '--poses', '5000', '--seed', '2', *terms, '--out',
                  str(tmp_path / 'run.csv')],
                 [*sim, '--kind', 'motion', '--poses', '2000', '--seed', '3', *terms, '--out',
                  str(tmp_path / 'val.csv')]):
        done = _cli(*args)
        assert done.returncode == 0, done.stderr
    done = _cli('identify', '--urdf', str(wrong), '--calibration', str(tmp_path / 'cal.yaml'),
                '--samples', str(tmp_path / 'run.csv'), '--out', str(tmp_path / 'dyn.yaml'))
    assert done.returncode == 0, done.stderr
    assert 'chosen: inertia+offsets+friction (Coulomb' in done.stdout
    errors = {}
    for name in ('cal', 'dyn'):
        done = _cli('estimate', '--urdf', str(wrong), '--calibration',
                    str(tmp_path / f'{name}.yaml'), '--samples', str(tmp_path / 'val.csv'),
                    '--out', str(tmp_path / f'w_{name}.csv'))
        assert done.returncode == 0, done.stderr
        errors[name] = float(done.stdout.split('true_* columns: ')[1].split()[0])
    assert 'dynamics: identified from run.csv (6 bodies, offsets, friction' in done.stdout
    print(f'phantom on another run: fit alone {errors["cal"]:.3f} N, identified '
          f'{errors["dyn"]:.3f} N')
    assert errors['dyn'] < 0.05 * errors['cal']
    # A file of still poses is no run to identify from: one line.
    done = _cli('identify', '--urdf', str(wrong), '--calibration', str(tmp_path / 'cal.yaml'),
                '--samples', str(tmp_path / 'cal.csv'), '--out', str(tmp_path / 'x.yaml'))
    assert done.returncode == 2
    assert done.stderr.count('\n') == 1 and 'identify needs' in done.stderr
    assert not (tmp_path / 'x.yaml').exists()


def _write_bag(path, robot, layout, samples):
    """Write a run's rows as a bag: joint states and gauges (JointState, same stamps)."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types

    def header(t):
        ns = int(round(t * 1e9))
        return types['std_msgs/msg/Header'](stamp=types['builtin_interfaces/msg/Time'](
            sec=ns // 10**9, nanosec=ns % 10**9), frame_id='')
    empty = np.array([], dtype=float)
    with Writer(path, version=9) as writer:
        joints = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState',
                                       typestore=store)
        gauges = writer.add_connection('/gauges', 'sensor_msgs/msg/JointState', typestore=store)
        for t, q, v, z in zip(samples.stamp, samples.positions, samples.velocities,
                              samples.readings):
            ns = int(round(t * 1e9))
            msg = types['sensor_msgs/msg/JointState'](header=header(t), name=robot.joint_names,
                                                      position=q, velocity=v, effort=empty)
            writer.write(joints, ns, store.serialize_cdr(msg, msg.__msgtype__))
            msg = types['sensor_msgs/msg/JointState'](header=header(t), name=layout.names,
                                                      position=empty, velocity=empty,
                                                      effort=np.asarray(z, dtype=float))
            writer.write(gauges, ns + 100, store.serialize_cdr(msg, msg.__msgtype__))


@pytest.mark.slow
def test_the_excitation_workflow_from_plan_to_estimate(tmp_path):
    """
    Plan an excitation, play it on the simulated arm, identify from its bag, estimate.

    The bag gives the same identification as the samples CSV of the same run, and the
    estimator node's own pipeline (estimate --causal) gains from it as estimate does.
    """
    from torque_calib_ros.core.files.samples import read_samples, write_samples
    g = ','.join(repr(float(x)) for x in GRAVITY)
    arm = Arm()
    wrong = tmp_path / 'vendor.urdf'
    wrong.write_text(perturb_inertials(URDF.read_text(), np.random.default_rng(5), (0.2, 0.2),
                                       (0.02, 0.02), (0.2, 0.2)))
    write_calibration(tmp_path / 'cal.yaml', arm.calibration)
    done = _cli('plan', '--excitation', '--urdf', str(wrong), '--period', '8', '--rate', '250',
                '--budget', '4', '--out', str(tmp_path / 'traj.csv'))
    assert done.returncode == 0, done.stderr
    terms = ['--offset-nm', '2', '--viscous-nm', '0.3', '--coulomb-nm', '0.5', '--max-force',
             '0', f'--gravity={g}', '--sensors', str(SENSORS)]
    done = _cli('simulate', '--urdf', str(URDF), '--kind', 'motion', '--trajectory',
                str(tmp_path / 'traj.csv'), *terms, '--out', str(tmp_path / 'run.csv'))
    assert done.returncode == 0, done.stderr
    done = _cli('simulate', '--urdf', str(URDF), '--kind', 'motion', '--poses', '2000',
                '--rate', '500', '--peak-speed', '1.0', '--seed', '3', *terms, '--out',
                str(tmp_path / 'val.csv'))
    assert done.returncode == 0, done.stderr
    run = read_samples(tmp_path / 'run.csv', arm.robot.joint_names, arm.layout.names,
                       loads=False)
    # Stamps as a bag holds them (whole nanoseconds, read back as sec + nanosec 1e-9), so
    # that the bag and the file are the same rows to the bit.
    ns = np.round(run.stamp * 1e9).astype(np.int64)
    run.stamp = ns // 10**9 + (ns % 10**9) * 1e-9
    _write_bag(tmp_path / 'run_bag', arm.robot, arm.layout, run)
    # What the bag holds as a file: a driver's positions and velocities, no accelerations.
    run.accelerations = None
    write_samples(tmp_path / 'run_v.csv', run, arm.robot.joint_names, arm.layout.names)
    outputs = {}
    for source in (['--samples', str(tmp_path / 'run_v.csv')],
                   ['--bag', str(tmp_path / 'run_bag'), '--gauge-type', 'joint_state']):
        out = tmp_path / f'dyn{len(outputs)}.yaml'
        done = _cli('identify', '--urdf', str(wrong), '--calibration', str(tmp_path / 'cal.yaml'),
                    *source, '--out', str(out))
        assert done.returncode == 0, done.stderr
        outputs[source[0]] = read_calibration(out).dynamics
    # The same rows from the bag as from the file: the same identification.
    by_file, by_bag = outputs['--samples'], outputs['--bag']
    assert by_bag.held_out_force_rms == pytest.approx(by_file.held_out_force_rms, rel=1e-9)
    assert by_bag.name == by_file.name
    for a, b in zip(by_bag.bodies, by_file.bodies):
        assert np.allclose(a.parameters, b.parameters, rtol=1e-9, atol=1e-12)
    errors = {}
    for name, extra in (('cal', []), ('dyn0', []), ('dyn1', []),
                        ('dyn0 --causal', ['--causal'])):
        done = _cli('estimate', '--urdf', str(wrong), '--calibration',
                    str(tmp_path / f'{name.split()[0]}.yaml'), '--samples',
                    str(tmp_path / 'val.csv'), *extra, '--out', str(tmp_path / 'w.csv'))
        assert done.returncode == 0, done.stderr
        errors[name] = float(done.stdout.split('true_* columns: ')[1].split()[0])
    print(f'phantom on another run after an excitation: {errors}')
    assert errors['dyn0'] < 0.05 * errors['cal']
    assert errors['dyn1'] == pytest.approx(errors['dyn0'], rel=0.02)
    assert errors['dyn0 --causal'] < 0.2 * errors['cal']


def test_rows_beyond_the_identification_run_are_counted(identified):
    arm, result, _ = identified
    dynamics, names = result.dynamics, arm.robot.joint_names
    ranges = dynamics.data['joint_range']
    inside = np.array([[(lo + hi) / 2 for lo, hi in (ranges[n] for n in names)]] * 5)
    assert dynamics.beyond_run(inside, names) is None
    outside = inside.copy()
    outside[2:, 3] = ranges[names[3]][1] + 0.5
    assert dynamics.beyond_run(outside, names) == (3, [names[3]])


def test_the_urdf_is_kept_and_said_so_when_nothing_beats_it(monkeypatch):
    """A fit worse than the URDF on held-out data is not written; the output says why."""
    from torque_calib_ros.core.identification import model_terms
    arm = Arm(offsets=False, wrong_urdf=False)
    fit = model_terms._Fitter.fit

    def doubled(self, terms, within, width=model_terms.FRICTION_VELOCITY):
        model = fit(self, terms, within, width)
        for body in model.bodies:
            body.parameters = 2.0 * body.parameters     # still consistent, twice too heavy
        return model
    monkeypatch.setattr(model_terms._Fitter, 'fit', doubled)
    earlier = DynamicsModel(['inertia'], [], {}, {'file': 'old_run.csv'}, {})
    result = identify_dynamics(arm.user_robot, replace(arm.calibration, dynamics=earlier),
                               arm.run(3.0, seed=4), terms=('inertia',))
    assert result.lines[0].startswith("replacing the calibration's dynamics identified from "
                                      'old_run.csv')
    assert not result.improved
    assert result.dynamics.bodies == [] and 'keeps the URDF model' in result.dynamics.note
    assert any(line.startswith('warning: no identified model beat the URDF') for line in
               result.lines)
    held = result.dynamics.held_out_force_rms
    assert held['inertia'] > held['urdf']
    assert result.calibration.link_inertials is None      # the estimate uses the URDF's
    assert result.calibration.inertials_text().startswith('dynamics: no identified model')
