"""
fit --bag: a session recorded with rosbags (mcap and sqlite3) fits like its samples CSV.

The session: the truth arm (Table 1 sensors, mount tilted) moves between planned still poses
with minimum-jerk moves; the weight changes twice (unloaded, then 0.5 kg at each end of a bar)
while the arm stands still at the last pose of a group, as the sim's operator does.
"""
from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.calibration.pose_planning import plan_poses
from torque_calib_ros.core.files.samples import read_samples, Samples
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.sim import truth
from torque_calib_ros.sim.routine import min_jerk
from torque_calib_ros.tools.cli import main

pytestmark = pytest.mark.slow

GRAVITY = ','.join(f'{g:.9f}' for g in TILTED_GRAVITY)
LOADS = [(0.0, (0.0, 0.0, 0.0)), (0.5, (0.1, 0.0, 0.03)), (0.5, (0.0, 0.1, 0.03))]
POSES = 36
RATE = 50.0          # Hz, joint states and gauges
MOVE, HOLD = 0.6, 1.2   # s
CHANGE_BEFORE_END = 0.3  # s: the load changes this long before the group's last hold ends
T0 = 1000.0          # s, first stamp
TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types


def stamp(t):
    ns = int(round(t * 1e9))
    return T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)


def parameter(name, value):
    array = isinstance(value, tuple)
    value_type = T['rcl_interfaces/msg/ParameterValue']
    return T['rcl_interfaces/msg/Parameter'](name=name, value=value_type(
        type=8 if array else 3, bool_value=False, integer_value=0,
        double_value=0.0 if array else float(value), string_value='',
        byte_array_value=np.array([], dtype=np.uint8), bool_array_value=np.array([], dtype=bool),
        integer_array_value=np.array([], dtype=np.int64),
        double_array_value=np.array(value if array else [], dtype=float),
        string_array_value=[]))


class Session:
    """A recorded calibration session and the samples CSV of its still poses."""

    def __init__(self, seed=4, move=MOVE):
        self.robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
        self.layout = self.robot.resolve_sensors(load_layout(SENSORS))
        self.arm = truth.TruthArm(self.robot, self.layout, truth.table1_sensors(0.01))
        rng = np.random.default_rng(seed)
        self.joints, self.gauges, self.events = [], [], []
        rows = []   # the CSV oracle: held pose, its load, its reading
        q = np.zeros(len(self.robot.joint_names))
        t = T0
        self.events.append((t - 0.5, 'new', LOADS[0]))
        plan = plan_poses(self.robot, self.layout, POSES, 0.5, [c for _, c in LOADS[1:]],
                          candidates=300)
        for k, pose in enumerate(plan.poses):
            mass, com, target = pose.load_kg, pose.load_com, pose.positions
            for tick in range(int(move * RATE)):
                p, v, _ = min_jerk(tick / (move * RATE))
                self._tick(t, q + p * (target - q), v * (target - q) / move, mass, com, 0.0, rng)
                t += 1 / RATE
            q = target
            # A still gauge's offset drifts slowly: constant over one hold here, so every
            # window of the hold averages to the same reading.
            offset = rng.normal(0.0, self.arm.noise)
            following = plan.poses[k + 1] if k + 1 < len(plan.poses) else pose
            next_load = (following.load_kg, following.load_com)
            last = next_load != (mass, com)
            change = t + HOLD - CHANGE_BEFORE_END
            if last:
                self.events.append((change, 'changed', next_load))
            else:
                rows.append((t, mass, com, q, self.arm.readings(q, load_kg=mass,
                                                                load_com=com) + offset))
            for tick in range(int(HOLD * RATE)):
                now_mass, now_com = next_load if last and t >= change else (mass, com)
                self._tick(t, q, np.zeros_like(q), now_mass, now_com, offset, rng)
                t += 1 / RATE
        self.held = POSES
        self.csv = Samples(np.array([r[0] for r in rows]), np.array([r[1] for r in rows]),
                           np.array([r[2] for r in rows]), np.array([r[3] for r in rows]),
                           np.array([r[4] for r in rows]))

    def _tick(self, t, q, v, mass, com, offset, rng):
        z = self.arm.readings(q, load_kg=mass, load_com=com) + offset
        # Tiny white noise on top, so averaging windows differ a little.
        self.joints.append((t, q.copy(), v.copy()))
        self.gauges.append((t, z + rng.normal(0.0, 1e-3 * self.arm.noise)))

    def write(self, path, storage, gauge_type='array', topics=('/joint_states', '/gauges'),
              events=True, gauge_msgtype=None):
        names = self.robot.joint_names
        with Writer(path, version=9, storage_plugin=storage) as writer:
            joints = writer.add_connection(topics[0], 'sensor_msgs/msg/JointState',
                                           typestore=TS)
            kind = gauge_msgtype or {'array': 'std_msgs/msg/Float64MultiArray',
                                     'joint_state': 'sensor_msgs/msg/JointState'}[gauge_type]
            gauges = writer.add_connection(topics[1], kind, typestore=TS)
            params = writer.add_connection(
                '/parameter_events', 'rcl_interfaces/msg/ParameterEvent',
                typestore=TS) if events else None
            queue = []
            for t, q, v in self.joints:
                msg = T['sensor_msgs/msg/JointState'](
                    header=T['std_msgs/msg/Header'](stamp=stamp(t), frame_id=''), name=names,
                    position=q, velocity=v, effort=np.array([], dtype=float))
                queue.append((t, joints, TS.serialize_cdr(msg, msg.__msgtype__)))
            for t, z in self.gauges:
                if kind == 'std_msgs/msg/Float64MultiArray':
                    msg = T[kind](layout=T['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
                                  data=np.asarray(z, dtype=float))
                elif kind == 'sensor_msgs/msg/JointState':
                    msg = T[kind](header=T['std_msgs/msg/Header'](stamp=stamp(t), frame_id=''),
                                  name=self.layout.names, position=np.array([], dtype=float),
                                  velocity=np.array([], dtype=float), effort=np.asarray(z))
                else:
                    msg = T[kind](data='not a gauge')
                queue.append((t + 1e-4, gauges, TS.serialize_cdr(msg, msg.__msgtype__)))
            for t, how, (mass, com) in (self.events if events else []):
                new = [parameter('load_mass', mass), parameter('load_com', com)]
                msg = T['rcl_interfaces/msg/ParameterEvent'](
                    stamp=stamp(t), node='/calibrate', new_parameters=new if how == 'new' else [],
                    changed_parameters=new if how == 'changed' else [], deleted_parameters=[])
                queue.append((t, params, TS.serialize_cdr(msg, msg.__msgtype__)))
            for t, conn, data in sorted(queue, key=lambda x: x[0]):
                writer.write(conn, int(round(t * 1e9)), data)
        return path


@pytest.fixture(scope='module')
def session():
    return Session()


def fit_bag(tmp_path, bag, capsys, *extra):
    code = main(['fit', '--urdf', str(ARM_URDF), '--sensors', str(SENSORS), '--gravity', GRAVITY,
                 '--bag', str(bag), '--out', str(tmp_path / 'bag.yaml'), '--model', 'compliance',
                 '--samples-out', str(tmp_path / 'bag.csv'), *map(str, extra)])
    out, err = capsys.readouterr()
    return code, out, err


def frame_vectors(cal, names):
    chosen = [s for s in cal.sensors if s.spec.name in names]
    return np.array([s.frame.as_vector() for s in chosen]), \
        np.array([s.frame_std for s in chosen])


@pytest.mark.parametrize('storage, gauge_type', [(StoragePlugin.MCAP, 'array'),
                                                 (StoragePlugin.SQLITE3, 'joint_state')])
def test_a_bag_fits_to_the_parameters_of_its_samples_csv(session, tmp_path, capsys, storage,
                                                         gauge_type):
    bag = session.write(tmp_path / 'session', storage, gauge_type)
    code, out, err = fit_bag(tmp_path, bag, capsys, '--gauge-type', gauge_type)
    assert code == 0, err
    # Every held pose is a still period; the two during which the weight changed are dropped.
    assert f'{session.held} still periods, {session.held - 2} used; dropped 2 during which ' \
        'the load changed' in out
    extracted = read_samples(tmp_path / 'bag.csv', session.robot.joint_names,
                             session.layout.names)
    assert len(extracted) == len(session.csv) == session.held - 2
    assert np.abs(extracted.positions - session.csv.positions).max() < 1e-4
    assert np.array_equal(extracted.load_kg, session.csv.load_kg)
    assert np.array_equal(extracted.load_com, session.csv.load_com)
    from_bag = fit_calibration(session.robot, session.layout, extracted, model='compliance')
    from_csv = fit_calibration(session.robot, session.layout, session.csv, model='compliance')
    names = {s.spec.name for s in from_csv.sensors if s.identifiable}
    # 34 samples leave Table 1's sensor 6 (its actual axis 110 deg from the nominal one)
    # too uncertain; the others are compared.
    assert len(names) >= 7
    assert names == {s.spec.name for s in from_bag.sensors if s.identifiable}
    bag_frames, std = frame_vectors(from_bag, names)
    csv_frames, _ = frame_vectors(from_csv, names)
    assert np.all(np.abs(bag_frames - csv_frames) < 0.05 * std)   # the same, to noise 1/20


def test_held_poses_reached_by_jumps_are_every_one_a_still_period(tmp_path, capsys):
    """A rig that reports the next pose at once (zero velocities all along): every pose."""
    jumping = Session(move=0.0)
    bag = jumping.write(tmp_path / 'jumps', StoragePlugin.MCAP)
    code, out, err = fit_bag(tmp_path, bag, capsys)
    assert code == 0, err
    assert f'{jumping.held} still periods, {jumping.held - 2} used; dropped 2 during which ' \
        'the load changed' in out


def test_load_segments_give_the_same_samples(session, tmp_path, capsys):
    bag = session.write(tmp_path / 'no_events', StoragePlugin.MCAP, events=False)
    code, _, err = fit_bag(tmp_path, bag, capsys)
    assert code == 2 and 'has no /parameter_events to take the loads from: give --loads' in err
    edges = [T0 - 1.0] + [e[0] for e in session.events[1:]] + [session.joints[-1][0] + 1.0]
    segments = [f'  - {{start: {a!r}, end: {b!r}, load_kg: {m}, load_com: {list(c)}}}'
                for (a, b), (m, c) in zip(zip(edges, edges[1:]), LOADS)]
    loads = tmp_path / 'loads.yaml'
    loads.write_text('segments:\n' + '\n'.join(segments) + '\n')
    code, out, err = fit_bag(tmp_path, bag, capsys, '--loads', loads)
    assert code == 0, err
    assert f'{session.held - 2} used; dropped 2' in out
    # Overlapping segments and a still period outside every segment: one line each.
    loads.write_text('segments:\n' + segments[0] + '\n' + segments[1].replace(
        repr(edges[1]), repr(edges[1] - 5.0), 1) + '\n' + segments[2] + '\n')
    code, _, err = fit_bag(tmp_path, bag, capsys, '--loads', loads)
    assert code == 2 and 'load segments overlap' in err and len(err.splitlines()) == 1
    loads.write_text('segments:\n' + segments[0] + '\n' + segments[2] + '\n')
    code, _, err = fit_bag(tmp_path, bag, capsys, '--loads', loads)
    assert code == 2 and 'is not covered by any load from' in err and len(err.splitlines()) == 1


def test_bad_bags_are_one_line_errors(session, tmp_path, capsys):
    bag = session.write(tmp_path / 'renamed', StoragePlugin.MCAP,
                        topics=('/arm/joint_states', '/gauges'))
    code, _, err = fit_bag(tmp_path, bag, capsys)
    assert code == 2 and 'has no topic /joint_states (its topics: ' in err
    assert '/arm/joint_states' in err and len(err.splitlines()) == 1
    wrong = session.write(tmp_path / 'wrong_type', StoragePlugin.SQLITE3,
                          gauge_msgtype='std_msgs/msg/String')
    code, _, err = fit_bag(tmp_path, wrong, capsys)
    assert code == 2 and '/gauges is std_msgs/msg/String, expected ' \
        'std_msgs/msg/Float64MultiArray' in err
    code, _, err = fit_bag(tmp_path, wrong, capsys, '--gauge-type', 'joint_state')
    assert code == 2 and 'expected sensor_msgs/msg/JointState' in err
    code, _, err = fit_bag(tmp_path, tmp_path / 'missing', capsys)
    assert code == 2 and 'cannot read bag' in err and len(err.splitlines()) == 1
    (tmp_path / 'junk').mkdir()
    code, _, err = fit_bag(tmp_path, tmp_path / 'junk', capsys)
    assert code == 2 and 'cannot read bag' in err and len(err.splitlines()) == 1
    code = main(['fit', '--urdf', str(ARM_URDF), '--sensors', str(SENSORS), '--samples',
                 str(tmp_path / 'bag.csv'), '--loads', 'x.yaml',
                 '--out', str(tmp_path / 'o.yaml')])
    assert code == 2 and '--loads and --samples-out go with --bag' in capsys.readouterr().err
