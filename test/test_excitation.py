"""plan --excitation: at rest at both ends, within every limit, and better than random."""
import os
import re
import subprocess
import sys

from conftest import ARM_URDF, ROOT, run_cli
import numpy as np
import pytest

from torque_calib_ros.core.identification import excitation
from torque_calib_ros.core.model.robot import Robot
import yaml

PANDA_URDF = ROOT / 'test' / 'data' / 'panda7.urdf'
PANDA_SENSORS = ROOT / 'test' / 'data' / 'panda7_sensors.yaml'
PANDA_LOCKED = {'panda_finger_joint1': 0.04, 'panda_finger_joint2': 0.04}
BUDGET = 3.0
CONDITION = re.compile(r'condition number ([\d.e+]+) \(a random trajectory within the same '
                       r'limits: ([\d.e+]+)\); (\d+) base parameters of (\d+)')
# Each run: the robot, the CLI's extra arguments, and what they mean.
RUNS = {
    'arm6': {'robot': lambda: Robot.from_file(ARM_URDF), 'period': 10.0, 'duration': 20.0,
             'rate': 100.0, 'keep_out': {'shoulder_lift_joint': (-2.5, 0.5)},
             'argv': ['--urdf', ARM_URDF, '--limits', 'shoulder_lift_joint=-2.5,0.5']},
    'panda7': {'robot': lambda: Robot.from_file(PANDA_URDF, locked_joints=PANDA_LOCKED),
               'period': 8.0, 'duration': 16.0, 'rate': 50.0,
               'keep_out': {'panda_joint1': (-1.0, 1.5)},
               'argv': ['--urdf', PANDA_URDF, '--sensors', PANDA_SENSORS, '--period', 8,
                        '--harmonics', 4, '--duration', 16, '--rate', 50,
                        '--limits', 'panda_joint1=-1,1.5']},
}
# The command line with the limit grid coarser than a peak: one point per top-harmonic cycle.
COARSE_GRID = ('import sys; from torque_calib_ros.core.identification import excitation; '
               'excitation.GRID_PER_CYCLE = 1; from torque_calib_ros.tools.cli import main; '
               'sys.exit(main(sys.argv[1:]))')


def run_command(argv, code=None):
    """Run the command line as users do: its own process, one OpenBLAS thread (__main__)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS='1')
    how = ['-m', 'torque_calib_ros'] if code is None else ['-c', code]
    return subprocess.run([sys.executable, *how, *map(str, argv)], capture_output=True,
                          text=True, cwd=ROOT, env=env, timeout=120)


def read_csv(path):
    with open(path, encoding='utf-8') as f:
        head = f.readline().strip().split(',')
    table = np.loadtxt(path, delimiter=',', skiprows=1)
    n = (len(head) - 1) // 3
    return head, table[:, 0], table[:, 1:1 + n], table[:, 1 + n:1 + 2 * n], table[:, 1 + 2 * n:]


@pytest.fixture(scope='module', params=sorted(RUNS))
def planned(request, tmp_path_factory):
    case = RUNS[request.param]
    folder = tmp_path_factory.mktemp(request.param)
    csv, yaml_path = folder / 'traj.csv', folder / 'out' / 'traj.yaml'
    yaml_path.parent.mkdir()
    done = run_command(['plan', '--excitation', *case['argv'], '--out', csv,
                        '--out-yaml', yaml_path, '--budget', BUDGET, '--seed', 4])
    assert done.returncode == 0, done.stderr
    robot = case['robot']()
    limits = excitation.excitation_limits(robot, keep_out=case['keep_out'])
    text = yaml_path.read_text(encoding='utf-8')
    doc = yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
    return {**case, 'name': request.param, 'robot': robot, 'limits': limits,
            'out': done.stdout, 'csv': read_csv(csv), 'yaml_text': text, 'yaml': doc}


def test_starts_and_ends_at_rest_at_mid_range(planned):
    head, stamp, q, v, a = planned['csv']
    robot = planned['robot']
    assert head[1:1 + len(robot.joint_names)] == [f'q:{n}' for n in robot.joint_names]
    assert len(stamp) == planned['duration'] * planned['rate'] + 1
    assert stamp[0] == 0.0 and stamp[-1] == pytest.approx(planned['duration'], abs=1e-12)
    # Mid-range of the URDF (the margin is the same at both ends), or of the keep-out.
    model = robot.model
    home = 0.5 * (model.lowerPositionLimit + model.upperPositionLimit)
    for name, (lo, hi) in planned['keep_out'].items():
        home[robot.joint_names.index(name)] = 0.5 * (lo + hi)
    for row in (0, -1):
        assert np.abs(q[row] - home).max() < 1e-9
        assert np.abs(v[row]).max() < 1e-9 and np.abs(a[row]).max() < 1e-9
    # Periodic: the second period repeats the first.
    half = len(stamp) // 2
    assert np.abs(q[:half] - q[half:-1]).max() < 1e-9


def test_written_samples_keep_every_limit(planned):
    _, stamp, q, v, a = planned['csv']
    robot, limits = planned['robot'], planned['limits']
    model = robot.model
    lower = np.array(model.lowerPositionLimit) + excitation.POSITION_MARGIN
    upper = np.array(model.upperPositionLimit) - excitation.POSITION_MARGIN
    for name, (lo, hi) in planned['keep_out'].items():
        k = robot.joint_names.index(name)
        lower[k], upper[k] = lo, hi
    speed = 0.5 * np.array(model.velocityLimit)
    assert np.all(q >= lower - 1e-12) and np.all(q <= upper + 1e-12)
    assert np.all(np.abs(v) <= speed + 1e-12)
    assert np.all(np.abs(a) <= 2.0 + 1e-12)
    # The motion is not timid: some limit is used to nearly all of it.
    assert max((np.abs(v) / speed).max(), np.abs(a).max() / 2.0) > 0.95
    # Finite differences of the written positions agree and keep the limits too.
    dt = np.diff(stamp)
    assert np.allclose(dt, 1.0 / planned['rate'], atol=1e-12)
    fd_v = (q[2:] - q[:-2]) / (2 * dt[0])
    fd_a = (q[2:] - 2 * q[1:-1] + q[:-2]) / dt[0] ** 2
    assert np.abs(fd_v - v[1:-1]).max() < 2e-3
    assert np.abs(fd_a - a[1:-1]).max() < 2e-2
    assert np.all(np.abs(fd_v) <= speed + 2e-3) and np.all(np.abs(fd_a) <= 2.0 + 2e-2)
    assert np.array_equal(limits.speed, speed)


def test_condition_number_beats_a_random_trajectory(planned):
    found = CONDITION.search(planned['out'])
    assert found, planned['out']
    condition, random_condition = float(found[1]), float(found[2])
    base, parameters = int(found[3]), int(found[4])
    # Measured (3 s budget, seed 4): arm6 6.4 against 233; panda7 (4 harmonics) 14 against 636.
    assert 3.0 * condition < random_condition
    n = len(planned['robot'].joint_names)
    assert parameters == 13 * n
    # The base columns are the full regressor's rank, on independent random states.
    regressor = excitation.TorqueRegressor(planned['robot'], planned['limits'],
                                           np.random.default_rng(4))
    rng = np.random.default_rng(11)
    states = [rng.uniform(-1.0, 1.0, size=(300, n)) for _ in range(3)]
    assert np.linalg.matrix_rank(regressor.full(*states)) == base == len(regressor.columns)
    # The printed number is the written trajectory's: recomputed from one period of rows.
    _, stamp, q, v, a = planned['csv']
    rows = np.flatnonzero(stamp < planned['period'] - 1e-9)
    rows = rows[::len(rows) // excitation.OBJECTIVE_POINTS]
    w = regressor.full(q[rows], v[rows], a[rows])[:, regressor.columns]
    assert np.linalg.cond(w / np.linalg.norm(w, axis=0)) == pytest.approx(condition, rel=1e-3)


def test_yaml_is_the_csv_as_joint_trajectory_fields(planned):
    text = planned['yaml_text']
    header = [line for line in text.splitlines() if line.startswith('#')]
    assert text.startswith('# trajectory_msgs/JointTrajectory')
    assert f'period {planned["period"]:g} s' in text and 'condition number' in header[-1]
    doc = planned['yaml']
    names = planned['robot'].joint_names
    assert set(doc) == {'joint_names', 'points'} and doc['joint_names'] == names
    points = doc['points']
    assert {tuple(p) for p in points} == {
        ('positions', 'velocities', 'accelerations', 'time_from_start')}
    assert {tuple(p['time_from_start']) for p in points} == {('sec', 'nanosec')}
    sec, nanosec = np.array([list(p['time_from_start'].values()) for p in points]).T
    assert sec.dtype.kind == 'i' and nanosec.min() >= 0 and nanosec.max() < 10 ** 9
    # Same points as the CSV, to the YAML's nine decimals.
    _, stamp, q, v, a = planned['csv']
    assert np.abs(sec + 1e-9 * nanosec - stamp).max() < 1e-9
    for key, values in (('positions', q), ('velocities', v), ('accelerations', a)):
        assert np.abs(np.array([p[key] for p in points]) - values).max() <= 5e-10


def test_yaml_fills_a_joint_trajectory_message(planned):
    msg = pytest.importorskip('trajectory_msgs.msg')
    duration = pytest.importorskip('builtin_interfaces.msg').Duration
    doc = planned['yaml']
    # The message constructors refuse a field they do not have.
    trajectory = msg.JointTrajectory(joint_names=doc['joint_names'], points=[
        msg.JointTrajectoryPoint(**dict(p, time_from_start=duration(**p['time_from_start'])))
        for p in doc['points']])
    last = trajectory.points[-1].time_from_start
    assert last.sec + 1e-9 * last.nanosec == pytest.approx(planned['duration'])


def test_printed_usage_is_within_the_limits(planned):
    lines = planned['out'].splitlines()
    rows = [line.split() for line in lines
            if line.split() and line.split()[0] in planned['robot'].joint_names]
    assert len(rows) == len(planned['robot'].joint_names)
    # range %, speed % (of the URDF limit, half of it allowed), accel %
    usage = np.array([[float(x) for x in r[-3:]] for r in rows])
    assert usage[:, 0].max() <= 100 and usage[:, 1].max() <= 50 and usage[:, 2].max() <= 100
    assert 'not checked: collisions' in planned['out']


def test_keep_out_is_respected_and_used(planned):
    _, _, q, _, _ = planned['csv']
    [(name, (lo, hi))] = planned['keep_out'].items()
    k = planned['robot'].joint_names.index(name)
    assert q[:, k].min() >= lo and q[:, k].max() <= hi
    assert q[:, k].max() - q[:, k].min() > 0.5


def test_limits_hold_analytically_on_a_dense_grid():
    robot = Robot.from_file(PANDA_URDF, locked_joints=PANDA_LOCKED)
    limits = excitation.excitation_limits(robot, 0.3, 1.5, {'panda_joint2': (-0.5, 1.0)})
    home = [0.0, 0.2, 0.0, -1.8, 0.0, 1.6, 0.7]
    plan = excitation.plan_excitation(robot, limits, excitation.FourierBasis(6.0, 3), home,
                                      budget=1.0)
    times = np.linspace(0.0, 6.0, 60001)
    q, v, a = plan.trajectory.evaluate(times)
    assert np.abs(q[[0, -1]] - home).max() < 1e-12
    assert np.abs(v[[0, -1]]).max() < 1e-12 and np.abs(a[[0, -1]]).max() < 1e-12
    assert np.all(q >= limits.lower) and np.all(q <= limits.upper)
    assert q[:, 1].min() >= -0.5 and q[:, 1].max() <= 1.0
    assert np.all(np.abs(v) <= 0.3 * 2.0 + 1e-12) and np.all(np.abs(a) <= 1.5 + 1e-12)
    assert plan.condition < plan.random_condition


def test_the_series_is_swevers_and_starts_at_rest():
    basis = excitation.FourierBasis(7.0, 4)
    home = np.array([0.3, -1.0])
    trajectory = excitation.Excitation(basis, home, np.random.default_rng(2).normal(
        size=(2, basis.size)))
    t = np.linspace(0.0, 7.0, 701)
    q, v, a = trajectory.evaluate(t)
    q0, sa, sb = trajectory.coefficients()
    w = basis.omega * np.arange(1, 5)
    swevers = q0 + (np.sin(np.outer(t, w)) @ (sa / w).T - np.cos(np.outer(t, w)) @ (sb / w).T)
    assert np.abs(swevers - q).max() < 1e-12
    assert np.abs(sa.sum(axis=1)).max() < 1e-12 and np.abs(sb @ np.arange(1, 5)).max() < 1e-12
    assert np.abs(q[[0, -1]] - home).max() < 1e-12 and np.abs(v[[0, -1]]).max() < 1e-12
    h = t[1] - t[0]
    assert np.abs((q[2:] - q[:-2]) / (2 * h) - v[1:-1]).max() < 1e-3 * np.abs(v).max()
    assert np.abs((v[2:] - v[:-2]) / (2 * h) - a[1:-1]).max() < 1e-3 * np.abs(a).max()


def test_a_continuous_joint_has_no_position_limit():
    text = ARM_URDF.read_text(encoding='utf-8')
    text = text.replace('<joint name="wrist_3_joint" type="revolute">',
                        '<joint name="wrist_3_joint" type="continuous">')
    robot = Robot(text)
    assert robot.continuous_joints()[-1]
    limits = excitation.excitation_limits(robot)
    assert limits.lower[-1] == -np.inf and limits.upper[-1] == np.inf
    plan = excitation.plan_excitation(robot, limits, excitation.FourierBasis(10.0, 5),
                                      budget=0.5)
    assert plan.trajectory.home[-1] == 0.0
    assert max(u.max() for u in plan.usage()) <= 1.0 + 1e-12


def test_a_missed_peak_is_scaled_down_and_said(tmp_path):
    # The optimiser overshoots between the coarse grid's points; the dense check scales.
    done = run_command(['plan', '--excitation', '--urdf', ARM_URDF, '--budget', 2,
                        '--out', tmp_path / 't.csv'], COARSE_GRID)
    assert done.returncode == 0, done.stderr
    assert re.search(r'scaled down to \d+\.\d %', done.stdout)
    _, _, q, v, a = read_csv(tmp_path / 't.csv')
    assert np.abs(v).max() <= 0.5 * 3.15 + 1e-12 and np.abs(a).max() <= 2.0 + 1e-12


@pytest.mark.parametrize('extra, message', [
    (['--limits', 'knee=0,1'], "--limits: unknown joint 'knee'"),
    (['--limits', 'elbow_joint=1,0'], '--limits elbow_joint: need lo < hi'),
    (['--limits', 'elbow_joint=0,9'], 'reaches outside its URDF limits'),
    (['--period', 0], '--period must be positive'),
    (['--period', -10], '--period must be positive'),
    (['--period', 'ten'], "argument --period: invalid float value: 'ten'"),
    (['--harmonics', 1], '--harmonics must be 2 to 20'),
    (['--harmonics', 21], '--harmonics must be 2 to 20'),
    (['--duration', 15], '--duration 15 s must be a whole number of --period 10 s'),
    (['--rate', 0], '--rate must be positive'),
    (['--speed-fraction', 1.5], '--speed-fraction must be in (0, 1]'),
    (['--max-acceleration', 0], '--max-acceleration must be positive'),
    (['--budget', -1], '--budget must be zero or more seconds'),
    (['--home', '0,0'], '--home needs 6 finite positions'),
    (['--home', '0,7,0,0,0,0'], '--home: shoulder_lift_joint at 7 is not inside'),
    (['--home', '0,-3,0,0,0,0', '--limits', 'shoulder_lift_joint=-2,0'], 'is not inside'),
    (['--rate', 1e6], 'points: at most 1000000'),
    (['--out-yaml', '{out}'], 'is --out: give the YAML another name'),
    (['--out-yaml', '{tmp}/missing/t.yaml'], 'missing does not exist'),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, extra, message):
    out = tmp_path / 't.csv'
    extra = [str(e).format(out=out, tmp=tmp_path) for e in extra]
    try:
        code, _, err = run_cli(['plan', '--excitation', '--urdf', ARM_URDF, '--out', out,
                                *extra], capsys)
    except SystemExit as stop:   # a usage error, from argparse
        code, err = stop.code, capsys.readouterr().err
    assert code == 2 and message in err and len(err.splitlines()) == 1, err
    assert not out.exists()


@pytest.mark.parametrize('extra, message', [
    ([], 'plan needs --sensors (the sensor layout) for static poses'),
    (['--sensors', ROOT / 'config' / 'sensors.yaml', '--period', 5],
     '--period goes with --excitation'),
])
def test_static_poses_refuse_what_is_not_theirs(tmp_path, capsys, extra, message):
    code, _, err = run_cli(['plan', '--urdf', ARM_URDF, '--out', tmp_path / 'p.yaml', *extra],
                           capsys)
    assert code == 2 and message in err and len(err.splitlines()) == 1, err
