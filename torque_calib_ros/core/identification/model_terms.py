"""
Identify the arm's dynamics from a run, with the model's terms chosen by held-out error.

A run that does not excite the dynamics (excitation_check.py) is refused before any fit,
or, forced, written with a warning. The candidates (inertials alone, with offsets, with
friction, with both) are each fitted on 60 % of the selection set and judged on the other
40 %, both ways round (first 60 % then last 60 %): the judge is the estimator's own wrench
(WrenchEstimator.estimate_many, the one definition of it) with nothing touching the tool,
so the score is the phantom force a user would see. The URDF's model (the calibration as
it is) is scored the same way; the candidate with the lowest held-out phantom is fitted
again on the whole run. When none beats the URDF, the URDF's model is kept and the output
says so. The selection set is the whole run when a second run validates it, else all but
the run's last block; the report set (held_out.py) is that second run or that block, which
neither fitted nor chose the model: its phantom force and each sensor's torque RMS [N m]
are the figures reported.
"""
from dataclasses import dataclass, replace

import numpy as np

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.forked import forked
from torque_calib_ros.core.identification.dynamics_fit import (fit_bodies, NOT_CONVERGED,
                                                               reduce_rows, weak_directions)
from torque_calib_ros.core.identification.excitation_check import check_excitation
from torque_calib_ros.core.identification.held_out import report_set, REPORT_SHARE, URDF
from torque_calib_ros.core.identification.regressor import PARAMETERS, ReadingRegressor
from torque_calib_ros.core.model.robot import body_name
from torque_calib_ros.core.model.stillness import STILL_VELOCITY
from torque_calib_ros.core.sensor_model.dynamics_model import (BodyInertial, DynamicsModel,
                                                               FRICTION_VELOCITY, model_name,
                                                               SensorTerms)

CANDIDATES = (('inertia',), ('inertia', 'offsets'), ('inertia', 'friction'),
              ('inertia', 'offsets', 'friction'))
# The Coulomb term's smoothing widths tried [rad/s] (a joint's friction turns over within
# some such speed; which one is the run's to say), on the best candidate with friction.
FRICTION_WIDTHS = (0.005, 0.01, 0.02, 0.05)
TRAIN_SHARE = 0.6
# Rows a fit uses, evenly spaced over its part of the run: a 1 kHz run's neighbours say the
# same, and what it holds above ~20 Hz no model of smoothed accelerations predicts.
MAX_ROWS = 5000


@dataclass
class Run:
    """A recording of the arm moving with nothing touching it: arrays of N rows."""

    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    readings: np.ndarray

    def __len__(self):
        return len(self.positions)

    def part(self, rows):
        return Run(self.positions[rows], self.velocities[rows], self.accelerations[rows],
                   self.readings[rows])


@dataclass
class Identification:
    dynamics: DynamicsModel
    calibration: object           # the input calibration with `dynamics` in it
    lines: list                   # what was done and found, for the user
    improved: bool                # False: the URDF's model was kept


class _Fitter:
    """Fits of one run's rows under one calibration, for any choice of terms."""

    def __init__(self, robot, base, run):
        self.robot, self.base, self.run = robot, base, run
        self.estimator = WrenchEstimator(robot, base, dynamics='full')
        if not self.estimator.loads.has_inertia:
            raise InputError('the model has no link mass: there is no dynamics to identify '
                             '(was the calibration fitted with --no-link-gravity?)')
        self.regressor = ReadingRegressor(self.estimator)
        self.rows = np.unique(np.linspace(0, len(run) - 1, min(len(run), MAX_ROWS)).astype(int))
        self.a, self.y = self.regressor.rows(run.positions[self.rows],
                                             run.velocities[self.rows],
                                             run.accelerations[self.rows],
                                             run.readings[self.rows])
        self.width = FRICTION_VELOCITY

    def rows_for(self, width):
        """Return the regressor rows with the Coulomb columns of smoothing `width`."""
        if width != self.width:
            self.regressor.set_coulomb(self.a, self.run.velocities[self.rows], width)
            self.width = width
        return self.a

    def columns(self, terms):
        c = self.regressor.columns
        index = [np.arange(c.inertial.stop)]
        if 'offsets' in terms:
            index.append(np.arange(c.offsets.start, c.offsets.stop))
        if 'friction' in terms:
            index += [np.arange(c.viscous.start, c.viscous.stop),
                      np.arange(c.coulomb.start, c.coulomb.stop)]
        return np.concatenate(index)

    def fit(self, terms, within, width=FRICTION_VELOCITY):
        """Fit `terms` on the run's rows in `within` (a slice of the run): a DynamicsModel."""
        keep = (self.rows >= within.start) & (self.rows < within.stop)
        a, y = self.rows_for(width)[keep][..., self.columns(terms)], self.y[keep]
        sigma = self.estimator.sigma.copy()
        result = None
        # Weighed by the calibration's noise first, then by each sensor's residual on this
        # run (model error, not noise, dominates a moving arm's): the second fit's weights.
        for _ in range(2):
            reduced = reduce_rows((a / sigma[:, None]).reshape(-1, a.shape[-1]),
                                  (y / sigma).ravel())
            result = fit_bodies(reduced, self.regressor.urdf, result)
            x = np.concatenate([result.parameters, result.linear])
            rms = np.sqrt(np.mean((y - a @ x)**2, axis=0))
            sigma = np.maximum(self.estimator.sigma, rms)
        return self.model(terms, result, width)

    def fit_job(self, job):
        """Return fit(*job): one piece of work for core/forked.py."""
        return self.fit(*job)

    def model(self, terms, result, width):
        c, loads = self.regressor.columns, self.estimator.loads
        names = [s.name for s in loads.layout.sensors]
        linear = iter(result.linear)
        offsets = ([next(linear) for _ in names] if 'offsets' in terms else [0.0] * len(names))
        f = len(c.friction_sensors)
        viscous = [next(linear) for _ in range(f)] if 'friction' in terms else [0.0] * f
        coulomb = [next(linear) for _ in range(f)] if 'friction' in terms else [0.0] * f
        sensors = {name: SensorTerms(float(o)) for name, o in zip(names, offsets)}
        for k, v, cc in zip(c.friction_sensors, viscous, coulomb):
            sensors[names[k]].viscous, sensors[names[k]].coulomb = float(v), float(cc)
        bodies = []
        model = loads.model
        for k, j in enumerate(c.bodies):
            block = slice(PARAMETERS * k, PARAMETERS * k + PARAMETERS)
            bodies.append(BodyInertial(model.names[j], body_name(model, j),
                                       result.parameters[block].copy(),
                                       self.regressor.urdf[block].copy()))
        weak = weak_directions(result, [b.link for b in bodies])
        return DynamicsModel(list(terms), bodies, sensors, {}, {}, friction_velocity=width,
                             weak=weak, warnings=[] if result.converged else [NOT_CONVERGED])

    def phantom(self, dynamics, within, run=None):
        """Return the phantom force (N, 3) of rows `within` of `run` (default this one's)."""
        cal = self.base if dynamics is None else replace(self.base, dynamics=dynamics)
        part = (run or self.run).part(within)
        est = WrenchEstimator(self.robot, cal, dynamics='full').estimate_many(
            part.positions, part.readings, velocities=part.velocities,
            accelerations=part.accelerations)
        return est.wrench[:, :3]

    def torque_rms(self, dynamics, run):
        """Return {sensor: RMS of its reading's residual on `run` [N m]} under `dynamics`."""
        rows = np.unique(np.linspace(0, len(run) - 1, min(len(run), MAX_ROWS)).astype(int))
        width = FRICTION_VELOCITY if dynamics is None else dynamics.friction_velocity
        a, y = self.regressor.rows(run.positions[rows], run.velocities[rows],
                                   run.accelerations[rows], run.readings[rows], width)
        # A row's units over its torque gain: N m about the sensor's axis, whatever the model.
        gain = np.linalg.norm(self.estimator.rows[:, 3:], axis=1)
        residual = (y - a @ self.vector(dynamics)) / gain
        names = [s.name for s in self.estimator.loads.layout.sensors]
        return {n: float(v) for n, v in zip(names, np.sqrt(np.mean(residual**2, axis=0)))}

    def vector(self, dynamics):
        """Return the regressor's unknowns x of `dynamics` (None: the URDF's, nothing else)."""
        c, x = self.regressor.columns, np.zeros(self.regressor.size)
        x[c.inertial] = (np.concatenate([b.parameters for b in dynamics.bodies])
                         if dynamics is not None and dynamics.bodies else self.regressor.urdf)
        if dynamics is not None:
            terms = [dynamics.sensors.get(s.name, SensorTerms())
                     for s in self.estimator.loads.layout.sensors]
            x[c.offsets] = [t.offset for t in terms]
            x[c.viscous] = [terms[k].viscous for k in c.friction_sensors]
            x[c.coulomb] = [terms[k].coulomb for k in c.friction_sensors]
        return x


def _rms(forces):
    return force_rms(np.concatenate(forces))


def choose_terms(fitter, terms, chosen_on, say, workers=1):
    """
    Choose the model's terms by held-out phantom force: -> (terms, width, held, per_fold).

    Each candidate (`terms` alone when given, else CANDIDATES; the URDF's model too) is
    fitted on 60 % of the first `chosen_on` rows and judged on the other 40 %, both ways
    round; the best with friction is tried again at each of FRICTION_WIDTHS. held: each
    model's phantom force RMS over both folds, by name; per_fold: its phantoms per fold.
    workers: processes for the fits (core/forked.py).
    """
    cut_first, cut_last = int(TRAIN_SHARE * chosen_on), chosen_on - int(TRAIN_SHARE * chosen_on)
    folds = ((slice(0, cut_first), slice(cut_first, chosen_on)),
             (slice(cut_last, chosen_on), slice(0, cut_last)))
    held, per_fold = {}, {}

    def judge(models, what):
        """Fit and judge each (terms, width) of `models`: -> [(held, terms, width)]."""
        line = f'{what}, each fitted on both 60 % parts'
        say(line, 0, len(models))
        fits = forked(fitter.fit_job, [(cand, train, width) for cand, width in models
                                       for train, _ in folds], workers)
        scored = []
        for k, (cand, width) in enumerate(models):
            name = model_name(cand, width)
            # Each fit judged as it comes, while the workers fit the next ones.
            per_fold[name] = [fitter.phantom(next(fits), test) for _, test in folds]
            held[name] = _rms(per_fold[name])
            scored.append((held[name], cand, width))
            say(line, k + 1, len(models))
        return scored

    # The URDF's model needs no fit.
    per_fold[URDF] = [fitter.phantom(None, test) for _, test in folds]
    held[URDF] = _rms(per_fold[URDF])
    candidates = [tuple(terms)] if terms else list(CANDIDATES)
    scored = judge([(cand, FRICTION_VELOCITY) for cand in candidates], 'candidate models')
    _, best, width = min(scored)
    if 'friction' in best:
        widths = [w for w in FRICTION_WIDTHS if w != FRICTION_VELOCITY]
        _, best, width = min(judge([(best, w) for w in widths], 'friction widths')
                             + [min(scored)])
    return best, width, held, per_fold


def identify_dynamics(robot, calibration, run, terms=None, data=None, stage=None,
                      validate=None, force=False, workers=1):
    """
    Identify the dynamics of `run` (Run) on top of `calibration`: an Identification.

    terms: a tuple of TERMS to use without choosing (inertia always), or None to choose by
    held-out error. data: what the run came from (file, sha256, ...), kept in the output.
    stage: a callable told each stage, and (text, done, total) as a counted one advances
    (progress on a terminal), or None. validate: (Run,
    what it came from) of a second run, the report set; None: the run's last block.
    force: write a run that does not excite the dynamics, with a warning, not refuse it.
    workers: processes for the fits (core/forked.py: more than 1 only in a process of one
    thread).
    """
    say = stage or (lambda *said: None)
    if len(run) < 50:
        raise InputError(f'{len(run)} rows: identification needs a run of the arm moving '
                         '(seconds of it; plan --excitation writes one)')
    if float(np.max(np.abs(run.velocities))) <= STILL_VELOCITY:
        raise InputError('the arm does not move in this run: identification needs it moving '
                         '(plan --excitation writes a trajectory to play)')
    check = check_excitation(robot, run.positions, run.velocities, run.accelerations)
    if not check.ok and not force:
        raise InputError(f'{check.text()}; identify --force writes it anyway, with a warning')
    replaced = []
    if calibration.dynamics is not None:
        # A new run replaces the old identification: it starts again from the static part.
        replaced = [f"replacing the calibration's dynamics identified from "
                    f"{calibration.dynamics.data.get('file', 'an earlier run')}: starting "
                    "again from the URDF (or the static fit's inertials)"]
        calibration = replace(calibration, dynamics=None)
    fitter = _Fitter(robot, calibration, run)
    n = len(run)
    chosen_on = n if validate is not None else n - int(REPORT_SHARE * n)
    best, width, held, per_fold = choose_terms(fitter, terms, chosen_on, say, workers)
    chosen = model_name(best, width)
    improved = held[chosen] < held[URDF]
    part = ('the run' if validate is not None else
            f'the first {100 * (1 - REPORT_SHARE):.0f} % of the run')
    lines = replaced + [
        check.text(),
        f'selection: held-out phantom force RMS (per axis) (fit on 60 % of {part}, judged on '
        f'40 %, both ways round; {chosen_on} of {n} rows):']
    for name, value in held.items():
        first, last = (_rms([f]) for f in per_fold[name])
        lines.append(f'  {name:<44} {value:8.3f} N  (last 40 %: {first:.3f} N, first 40 %: '
                     f'{last:.3f} N)')
    say(f'fitting {chosen} on the whole run')
    # Written when it beats the URDF; judged on a second run whether or not. Without a
    # second run, the report set judges the terms fitted on the rows before it.
    whole = improved or validate is not None
    jobs = ([(best, slice(0, n), width)] if whole else []) + (
        [(best, slice(0, chosen_on), width)] if validate is None else [])
    fits = list(forked(fitter.fit_job, jobs, workers))
    fitted = fits[0] if whole else None
    if improved:
        dynamics = fitted
        lines.append(f'chosen: {chosen} ({held[chosen]:.3f} N held out, the URDF '
                     f'{held[URDF]:.3f} N)')
    else:
        dynamics = DynamicsModel([], [], {}, {}, {}, note='no identified model beat the URDF on '
                                 'held-out data: the calibration keeps the URDF model')
        lines.append(f'warning: {dynamics.note} ({held[URDF]:.3f} N against '
                     f'{held[chosen]:.3f} N for {chosen})')
    say(f'judging {chosen} on the report set')
    report, report_lines = report_set(fitter, fits[-1], chosen_on, validate)
    lines += report_lines
    dynamics.held_out_force_rms = held
    dynamics.report = report
    if not check.ok:
        dynamics.warnings.insert(0, f'written with --force: {check.text()}')
    lines += [f'warning: {w}' for w in dynamics.warnings]
    # Where the run went: beyond it, an estimate extrapolates the identified model.
    ranges = {name: [float(lo), float(hi)] for name, lo, hi in zip(
        robot.joint_names, run.positions.min(axis=0), run.positions.max(axis=0))}
    dynamics.data = dict(data or {}, rows=n, rows_fitted=int(len(fitter.rows)),
                         joint_range=ranges, excitation=check.document())
    lines += [f'  {w}' for w in dynamics.weak]
    return Identification(dynamics, replace(calibration, dynamics=dynamics), lines, improved)
