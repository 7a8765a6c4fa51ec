"""
An excitation trajectory for identifying the arm's dynamics: a Fourier series per joint.

Per joint j, with w = 2 pi / period and L harmonics (Swevers, Ganseman, Tukel, De Schutter,
Van Brussel 1997),

    q_j(t) = q0_j + sum_l [a_jl / (w l) sin(w l t) - b_jl / (w l) cos(w l t)].

Starting at rest at the home pose (q = home, qd = qdd = 0 at t = 0) is linear in the
coefficients: q0_j = home_j + sum_l b_jl / (w l), sum_l a_jl = 0 and sum_l l b_jl = 0.
The series is periodic, so it ends where and as it started. The coefficients are searched
in the null space of the last two constraints, so every candidate starts and ends at rest.
The limits (position, speed, acceleration) are linear in the coefficients as well: the
optimiser keeps them on a grid, and a dense check afterwards scales the motion down
towards home if the grid missed a peak. The objective is the condition number of the
joint-torque regressor (10 inertial parameters per body, an offset, viscous and Coulomb
friction per joint) on its base columns, each column normalised.
"""
import dataclasses
import time

import numpy as np
import pinocchio as pin

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.robot import LIMIT_MARGIN
from torque_calib_ros.core.sensor_model.dynamics_model import coulomb

DEFAULT_PERIOD = 10.0            # s
DEFAULT_HARMONICS = 5
MAX_HARMONICS = 20               # the optimiser's grid and gradient grow with them
DEFAULT_PERIODS = 2              # played back to back: the recording's length
DEFAULT_SPEED_FRACTION = 0.5     # of the URDF velocity limit
DEFAULT_MAX_ACCELERATION = 2.0   # rad/s^2 (m/s^2 for prismatic joints)
DEFAULT_SPEED = 2.0              # rad/s where the URDF gives no velocity limit
DEFAULT_BUDGET = 20.0            # s of optimisation
POSITION_MARGIN = 0.05           # rad (m) inside the URDF limits, at most a tenth of the range
COULOMB_WIDTH = 0.01             # rad/s: tanh(v / width) stands for the friction's sign
OBJECTIVE_POINTS = 100           # regressor samples per period
GRID_PER_CYCLE = 20              # limit-grid points per cycle of the top harmonic
# Between grid points a peak overshoots by at most about 1 - cos(pi / GRID_PER_CYCLE) of
# the limit (1.2 %): the optimiser aims this much below the limits so that the check rarely
# has to scale anything. A denser grid costs the optimiser more than it gains.
GRID_SLACK = 0.015
CHECK_PER_CYCLE = 1000           # the final check's
# What the check can miss is about 1 - cos(pi / CHECK_PER_CYCLE) (5e-6): the result stays
# this much further inside, so that no finer look finds it beyond a limit.
CHECK_SLACK = 1e-4
RANK_TOLERANCE = 1e-6            # |R_kk| relative to the largest: a base column
RANDOM_DRAWS = 9                 # random feasible trajectories: the comparison, the starts
STARTS = 3                       # the best random draws optimised, each START_SECONDS or more
START_SECONDS = 5.0


@dataclasses.dataclass(frozen=True)
class Limits:
    """Per joint: position range (+-inf unbounded), speed and acceleration allowed."""

    lower: np.ndarray
    upper: np.ndarray
    speed: np.ndarray
    acceleration: np.ndarray
    velocity_limit: np.ndarray    # the URDF's (or the default), which `speed` is a share of


def excitation_limits(robot, speed_fraction=DEFAULT_SPEED_FRACTION,
                      max_acceleration=DEFAULT_MAX_ACCELERATION, keep_out=None):
    """Return the limits: URDF less a margin, within the keep-out {joint: (lo, hi)}."""
    if not 0.0 < speed_fraction <= 1.0:
        raise InputError(f'--speed-fraction must be in (0, 1], got {speed_fraction:g}')
    if not (np.isfinite(max_acceleration) and max_acceleration > 0.0):
        raise InputError(f'--max-acceleration must be positive, got {max_acceleration:g}')
    urdf_lower, urdf_upper = (v + s * LIMIT_MARGIN for v, s in
                              zip(robot.position_limits(), (1.0, -1.0)))
    margin = np.minimum(POSITION_MARGIN, 0.1 * (urdf_upper - urdf_lower))
    lower, upper = urdf_lower + margin, urdf_upper - margin
    for k, (lo, hi) in robot.keep_outs(keep_out).items():
        lower[k], upper[k] = max(lower[k], lo), min(upper[k], hi)
    velocity = robot.speed_limits(DEFAULT_SPEED)
    return Limits(lower, upper, speed_fraction * velocity,
                  np.full(len(lower), float(max_acceleration)), velocity)


def check_home(robot, limits, home=None):
    """Return the home pose: given, or mid-range (0 unbounded); strictly inside the limits."""
    given = home is not None
    if not given:
        bounded = np.isfinite(limits.lower) & np.isfinite(limits.upper)
        home = np.zeros(len(bounded))
        home[bounded] = 0.5 * (limits.lower[bounded] + limits.upper[bounded])
    home = np.asarray(home, dtype=float)
    if home.shape != limits.lower.shape or not np.all(np.isfinite(home)):
        raise InputError(f'--home needs {len(limits.lower)} finite positions, in the order '
                         f'{",".join(robot.joint_names)}')
    # Strictly inside: the motion is scaled towards home, which needs room on both sides.
    inside = (home > limits.lower) & (home < limits.upper)
    if not inside.all():
        k = int(np.flatnonzero(~inside)[0])
        raise InputError(f'{"--home: " if given else "home: "}{robot.joint_names[k]} at '
                         f'{home[k]:g} is not inside the excitation limits '
                         f'[{limits.lower[k]:g}, {limits.upper[k]:g}]')
    return home


class FourierBasis:
    """The series' time functions, reduced to the coefficients that start at rest."""

    def __init__(self, period, harmonics):
        if not (np.isfinite(period) and period > 0.0):
            raise InputError(f'--period must be positive, got {period:g}')
        if not 2 <= harmonics <= MAX_HARMONICS:
            raise InputError(f'--harmonics must be 2 to {MAX_HARMONICS} (one cannot start at '
                             f'rest), got {harmonics}')
        self.period, self.harmonics = float(period), int(harmonics)
        self.omega = 2.0 * np.pi / self.period
        self.order = np.arange(1, self.harmonics + 1, dtype=float)
        # scipy (0.5 s of import) is imported where it is used here: every command's options
        # are built with plan's, whose defaults come from this module.
        from scipy.linalg import null_space
        ones, zeros = np.ones(self.harmonics), np.zeros(self.harmonics)
        # Rows: qd(0) = sum a = 0, qdd(0) = w sum l b = 0. Columns of `null`: (a, b) free.
        self.null = null_space(np.array([np.r_[ones, zeros], np.r_[zeros, self.order]]))

    @property
    def size(self):
        return self.null.shape[1]

    def grid(self, per_cycle):
        """Return per_cycle points per cycle of the top harmonic, over one period."""
        count = per_cycle * self.harmonics
        return np.arange(count) * (self.period / count)

    def matrices(self, times):
        """(position - home, velocity, acceleration) per reduced coefficient, (T, size)."""
        wl = self.omega * self.order
        s, c = np.sin(np.outer(times, wl)), np.cos(np.outer(times, wl))
        return (np.hstack([s / wl, (1.0 - c) / wl]) @ self.null,
                np.hstack([c, s]) @ self.null, np.hstack([-wl * s, wl * c]) @ self.null)


@dataclasses.dataclass(frozen=True)
class Excitation:
    """A planned trajectory: home pose and reduced coefficients (joints, basis.size)."""

    basis: FourierBasis
    home: np.ndarray
    x: np.ndarray

    def evaluate(self, times):
        """Positions, velocities, accelerations (T, joints) at `times` [s]."""
        p, v, a = self.basis.matrices(np.asarray(times, dtype=float))
        return self.home + p @ self.x.T, v @ self.x.T, a @ self.x.T

    def coefficients(self):
        """Swevers' (q0, a, b): q0 (joints,), a and b (joints, harmonics) [rad/s]."""
        full = self.x @ self.basis.null.T
        a, b = full[:, :self.basis.harmonics], full[:, self.basis.harmonics:]
        return self.home + (b / (self.basis.omega * self.basis.order)).sum(axis=1), a, b


def peak_usage(trajectory, limits, times):
    """Per joint the peak share of each limit: (position, speed, acceleration)."""
    q, v, a = trajectory.evaluate(times)
    dev = q - trajectory.home
    with np.errstate(divide='ignore', invalid='ignore'):
        room = np.where(dev > 0.0, limits.upper - trajectory.home,
                        trajectory.home - limits.lower)
        position = np.where(dev == 0.0, 0.0, np.abs(dev) / room).max(axis=0)
    return (position, np.abs(v).max(axis=0) / limits.speed,
            np.abs(a).max(axis=0) / limits.acceleration)


class TorqueRegressor:
    """Joint torques linear in the dynamics parameters; the base columns found once."""

    def __init__(self, robot, limits, rng, samples=200):
        self.robot, self.data = robot, robot.model.createData()
        n = len(robot.joint_names)
        # Independent random states excite every combination the structure allows.
        lower = np.where(np.isfinite(limits.lower), limits.lower, -np.pi)
        upper = np.where(np.isfinite(limits.upper), limits.upper, np.pi)
        q = rng.uniform(lower, upper, size=(samples, n))
        v = rng.uniform(-limits.speed, limits.speed, size=(samples, n))
        a = rng.uniform(-limits.acceleration, limits.acceleration, size=(samples, n))
        full = self.full(q, v, a)
        self.parameters = full.shape[1]
        norms = np.linalg.norm(full, axis=0)
        live = np.flatnonzero(norms > 1e-12 * norms.max())
        from scipy.linalg import qr   # as in FourierBasis: plan's run only
        _, r, pivots = qr(full[:, live] / norms[live], mode='economic', pivoting=True)
        diagonal = np.abs(np.diag(r))
        self.columns = np.sort(live[pivots[diagonal > RANK_TOLERANCE * diagonal[0]]])

    def full(self, q, v, a):
        """All columns, (T * joints, 13 joints): inertial, offsets, viscous, Coulomb."""
        model, data = self.robot.model, self.data
        inertial = np.concatenate([
            pin.computeJointTorqueRegressor(model, data, self.robot.configuration(qk), vk, ak)
            for qk, vk, ak in zip(q, v, a)])
        eye = np.tile(np.eye(q.shape[1]), (len(q), 1))
        speed = np.asarray(v).reshape(-1, 1)
        return np.hstack([inertial, eye, eye * speed, eye * coulomb(speed, COULOMB_WIDTH)])

    def condition(self, q, v, a):
        """Condition number of the base columns, each scaled to unit norm."""
        w = self.full(q, v, a)[:, self.columns]
        gram = w.T @ w
        norms = np.sqrt(np.diag(gram))
        if not np.all(norms > 0.0):
            return np.inf
        # From the Gram matrix, half the cost of an SVD: good to 1e-4 below 1e6.
        eig = np.linalg.eigvalsh(gram / np.outer(norms, norms))
        return float(np.sqrt(eig[-1] / eig[0])) if eig[0] > 0.0 else np.inf


@dataclasses.dataclass(frozen=True)
class ExcitationPlan:
    """The trajectory and what it achieves."""

    trajectory: Excitation
    limits: Limits
    condition: float
    random_condition: float     # median of RANDOM_DRAWS random feasible trajectories
    base_parameters: int
    parameters: int
    scale: float                # below 1: scaled down after the optimiser to keep the limits
    seconds: float

    def usage(self):
        return peak_usage(self.trajectory, self.limits,
                          self.trajectory.basis.grid(CHECK_PER_CYCLE))


class _OutOfTime(Exception):
    pass


def _used(basis, home, limits, x):
    """Return the largest share of any limit that coefficients x use (dense check)."""
    trajectory = Excitation(basis, home, x)
    return max(u.max() for u in peak_usage(trajectory, limits, basis.grid(CHECK_PER_CYCLE)))


def _fit(basis, home, limits, x, share=1.0):
    """Scale coefficients x so that the tightest limit is used to `share`."""
    return x * (share * (1.0 - CHECK_SLACK) / _used(basis, home, limits, x))


def _limit_rows(basis, home, limits):
    """Write the limits on the grid as G x <= 1, x the reduced coefficients by joint."""
    from scipy.linalg import block_diag   # as in FourierBasis: plan's run only
    p, v, a = basis.matrices(basis.grid(GRID_PER_CYCLE))
    blocks = []
    for j in range(len(home)):
        rows = [v / limits.speed[j], -v / limits.speed[j],
                a / limits.acceleration[j], -a / limits.acceleration[j]]
        if np.isfinite(limits.upper[j]):
            rows.append(p / (limits.upper[j] - home[j]))
        if np.isfinite(limits.lower[j]):
            rows.append(-p / (home[j] - limits.lower[j]))
        blocks.append(np.vstack(rows))
    return block_diag(*blocks)


def plan_excitation(robot, limits, basis, home=None, seed=0, budget=DEFAULT_BUDGET,
                    stage=None):
    """
    Optimise the trajectory's condition number within `budget` seconds.

    stage: told each stage, and (text, done, total) after each optimiser start, or None.
    """
    stage = stage or (lambda *said: None)
    from scipy.optimize import minimize   # as in FourierBasis: plan's run only
    start = time.monotonic()
    if not (np.isfinite(budget) and budget >= 0.0):
        raise InputError(f'--budget must be zero or more seconds, got {budget:g}')
    home = check_home(robot, limits, home)
    n = len(home)
    rng = np.random.default_rng(seed)
    regressor = TorqueRegressor(robot, limits, rng)
    times = np.arange(OBJECTIVE_POINTS) * (basis.period / OBJECTIVE_POINTS)

    def condition(x):
        return regressor.condition(*Excitation(basis, home, x.reshape(n, -1)).evaluate(times))

    stage(f'{RANDOM_DRAWS} random trajectories within the limits')
    draws = [_fit(basis, home, limits, rng.standard_normal((n, basis.size)))
             for _ in range(RANDOM_DRAWS)]
    random_conditions = [condition(x) for x in draws]
    best = [min(random_conditions), draws[int(np.argmin(random_conditions))].ravel()]
    g = _limit_rows(basis, home, limits)
    bound = 1.0 - GRID_SLACK
    deadline = start + budget   # each start's, set below

    def objective(x):
        if time.monotonic() > deadline:
            raise _OutOfTime
        value = condition(x)
        # Every point tried counts, the finite differences' too: all are trajectories.
        if value < best[0] and (g @ x).max() <= 1.0:
            best[:] = value, x.copy()
        return np.log(min(value, 1e16))

    constraint = {'type': 'ineq', 'fun': lambda x: bound - g @ x, 'jac': lambda x: -g}
    count = int(np.clip(budget // START_SECONDS, 1, STARTS))
    starts = [draws[k] for k in np.argsort(random_conditions)[:count]]
    for k, x0 in enumerate(starts):
        stage(f'optimising the condition within {budget:g} s (best so far {best[0]:.4g})', k,
              len(starts))
        remaining = start + budget - time.monotonic()
        if remaining <= 0.0:
            break
        deadline = time.monotonic() + remaining / (len(starts) - k)
        x0 = _fit(basis, home, limits, x0, 0.9).ravel()
        try:
            minimize(objective, x0, method='SLSQP', constraints=[constraint],
                     options={'maxiter': 500, 'ftol': 1e-6})
        except _OutOfTime:
            pass
    stage(f'optimising the condition within {budget:g} s (best {best[0]:.4g})', len(starts),
          len(starts))
    x = best[1].reshape(n, -1)
    # Only ever scaled down: a motion already inside its limits stays as optimised.
    scale = min(1.0, (1.0 - CHECK_SLACK) / _used(basis, home, limits, x))
    x = x * scale
    return ExcitationPlan(Excitation(basis, home, x), limits, condition(x.ravel()),
                          float(np.median(random_conditions)), len(regressor.columns),
                          regressor.parameters, scale, time.monotonic() - start)
