"""
Fault campaign: bad messages, parameters, files and processes against the real nodes.

Every case is tried and counted: no crash (the node still runs, no traceback), no complete
sample lost, no wrench published from rejected input, and the rejection's reason visible
(log, /diagnostics or the service's answer). Run alone: pytest -m fault_campaign. The
table of cases is written to $TMPDIR/torque_calib_ros.fault_campaign.md.
"""
import math
import os
import re
import shutil
import signal
import subprocess
import tempfile

from conftest import ARM_URDF, SENSORS
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from test_nodes_calibrate import Operator, SAMPLE_LINE
from test_nodes_calibrate import start as start_calibrate
import test_nodes_estimator as estimator_tests
from test_nodes_estimator import Feed, force, STALE_TIMEOUT, STARTUP, TOLERANCE, WAIT

from torque_calib_ros.core.files.samples import read_samples, SampleJournal
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes.plumbing.stamps import time_message
from torque_calib_ros.sim.routine import mount_gravity
from torque_calib_ros.sim.truth import (CALIBRATION_BAR, calibration_samples, random_positions,
                                        table1_sensors, TruthArm)
from torque_calib_ros.tools.demo.processes import NodeProcess, Session

pytestmark = [pytest.mark.ros, pytest.mark.fault_campaign]

REPEAT = 5            # bad messages sent per message case
FLOOD_RATE = 5000.0   # Hz: 10x the sim's 500 Hz
FLOOD_SECONDS = 3.0
RSS_GROWTH_MB = 30.0  # bounded memory under the flood
PUSH = [1.0, -0.5, 2.0, 0.0, 0.0, 0.0]
RESULTS = []          # (group, case, tried, outcome)


def record(group, case, tried, outcome):
    # Paths of this run's temporary folders say nothing in the table.
    outcome = re.sub(r'/tmp/pytest-of-[^/]+/pytest-\d+/[^/ ]+/', '<tmp>/', outcome)
    RESULTS.append((group, case, tried, outcome))


@pytest.fixture(scope='module', autouse=True)
def campaign_table(request):
    yield
    lines = ['| group | case | tried | outcome |', '| --- | --- | --- | --- |']
    lines += [f'| {g} | {c} | {n} | {o} |' for g, c, n, o in RESULTS]
    path = os.path.join(tempfile.gettempdir(), 'torque_calib_ros.fault_campaign.md')
    with open(path, 'w', encoding='utf-8') as f:
        f.write('\n'.join(lines) + '\n')
    reporter = request.config.pluginmanager.get_plugin('terminalreporter')
    if reporter is not None:
        reporter.write_line(f'fault campaign: {len(RESULTS)} cases, table in {path}')


# test_nodes_estimator's fixtures: the oracle arm, and an estimator fed stamped joint_state
# gauges from this process.
arm = estimator_tests.arm
estimator = estimator_tests.stamped


def alive_and_right(node, feed, arm):
    good = feed.wrench_for(arm.gauges(PUSH))
    assert force(good) == pytest.approx(PUSH[:3], abs=TOLERANCE)
    assert node.alive() and 'Traceback' not in node.log()


def names_with_duplicate(arm):
    return arm.layout.names + ['s1']


# (case, names (None: the sensors), readings (None: a good push, then changed), warning)
MESSAGE_CASES = [
    ('wrong length', None, [1.0] * 7, '8 names and 7 efforts'),
    ('NaN', None, [1.0] * 3 + [math.nan] + [1.0] * 4, 'NaN or inf (s4)'),
    ('inf', None, [1.0] * 7 + [-math.inf], 'NaN or inf (forearm_bend)'),
    ('unknown names', ['s1', 's2', 's3', 's4', 's5', 's6', 'upper_arm_bend', 'forearm_bend',
                       'elbow_x'], [1.0] * 9, 'unknown sensors elbow_x'),
    ('missing names', ['s1', 's2', 's3', 's4', 's5', 's6', 'upper_arm_bend'], [1.0] * 7,
     'sensors missing: forearm_bend'),
    ('duplicate names', 'duplicate', [1.0] * 9, 'sensors named twice: s1'),
    ('empty message', [], [], 'sensors missing: s1'),
]


@pytest.mark.parametrize('case, names, readings, warning', MESSAGE_CASES,
                         ids=[c[0] for c in MESSAGE_CASES])
def test_bad_gauge_messages(arm, estimator, case, names, readings, warning):
    node, feed = estimator
    names = names_with_duplicate(arm) if names == 'duplicate' else names

    def empty_pair(readings, names):
        stamp = feed.now()
        feed.joints(stamp)
        msg = JointState()
        msg.header.stamp = time_message(stamp)
        feed.gauge_pub.publish(msg)
        return msg.header.stamp

    send = empty_pair if case == 'empty message' else feed.pair
    bad = [send(readings, names) for _ in range(REPEAT)]

    def warned():
        bad.append(send(readings, names))
        feed.session.spin_for(0.05)
        return warning in node.log()
    feed.session.spin_until(warned, WAIT, f'the warning about {case}')
    alive_and_right(node, feed, arm)
    assert not [m for m in feed.out if m.header.stamp in bad]
    record('messages', case, len(bad), f'dropped, logged "{warning}", 0 wrenches')


def fault_values(feed):
    for array in reversed(feed.diagnostics):
        for status in array.status:
            if status.name.endswith('sensor faults'):
                return {kv.key: kv.value for kv in status.values}
    return {}


def test_absurd_finite_gauge_is_named_and_left_out(arm, estimator):
    node, feed = estimator
    readings = arm.gauges(PUSH)
    readings[2] = 1e300
    msg = feed.wrench_for(readings)
    # The others determine the wrench: it is the push, not a number built on 1e300.
    assert force(msg) == pytest.approx(PUSH[:3], abs=TOLERANCE)
    feed.session.spin_until(lambda: 's3' in fault_values(feed).get('suspect_sensors', ''),
                            WAIT, 's3 named in /diagnostics')
    assert 'outside the range' in fault_values(feed)['s3']
    record('messages', 'absurd finite value (1e300)', 1,
           'sensor named (ERROR, suspect_sensors=s3), excluded, wrench from the other 7 exact')


def test_out_of_order_duplicate_and_future_stamps(arm, estimator):
    node, feed = estimator
    readings = arm.gauges(PUSH)
    now = feed.now()
    feed.joints(now - 0.004)
    feed.joints(now)
    feed.gauges(now, readings)
    feed.session.spin_until(lambda: any(m.header.stamp == time_message(now) for m in feed.out),
                            WAIT, 'the in-order sample')
    cases = [('out-of-order stamp', now - 0.004, 'not newer than the last one used'),
             ('duplicate stamp', now, 'repeats the last one used'),
             ('far-future stamp', now + 3600.0, "ahead of this node's clock")]
    for case, stamp, warning in cases:
        for _ in range(REPEAT):
            feed.gauges(stamp, readings)
        feed.session.spin_until(lambda: warning in node.log(), WAIT, f'the {case} warning')
        feed.session.spin_for(0.2)
        outputs = [m for m in feed.out if m.header.stamp == time_message(stamp)]
        assert len(outputs) <= (1 if case == 'duplicate stamp' else 0)
        record('messages', case, REPEAT, f'dropped, logged "{warning}", 0 wrenches')
    alive_and_right(node, feed, arm)


def rss_mb(pid):
    with open(f'/proc/{pid}/status', encoding='utf-8') as f:
        return int(re.search(r'VmRSS:\s+(\d+)', f.read()).group(1)) / 1024.0


def test_flood_at_ten_times_the_rate(arm, estimator):
    node, feed = estimator
    before = rss_mb(node.process.pid)
    readings = arm.gauges(PUSH)
    sent, deadline = 0, feed.now() + FLOOD_SECONDS
    while feed.now() < deadline:
        for _ in range(int(FLOOD_RATE / 100)):
            feed.pair(readings)
            sent += 1
        feed.session.spin_for(0.01)
    after = rss_mb(node.process.pid)
    alive_and_right(node, feed, arm)
    assert after - before < RSS_GROWTH_MB
    record('messages', f'flood at {FLOOD_RATE:g} Hz for {FLOOD_SECONDS:g} s', sent,
           f'alive, memory {before:.0f} -> {after:.0f} MB, output right afterwards')


def set_parameter(session, node_name, name, value):
    client = session.node.create_client(SetParameters, f'/{node_name}/set_parameters')
    answer = session.call(client, SetParameters.Request(
        parameters=[Parameter(name, value=value).to_parameter_msg()]), WAIT)
    return answer.results[0]


def get_parameter(session, node_name, name):
    client = session.node.create_client(GetParameters, f'/{node_name}/get_parameters')
    answer = session.call(client, GetParameters.Request(names=[name]), WAIT)
    return parameter_value_to_python(answer.values[0])


PARAMETER_CASES = [
    ('stale_timeout', 'soon', 'wrong type'),
    ('stale_timeout', -1.0, 'out of range'),
    ('stale_timeout', 1e9, 'out of range'),
    ('fault_window', 10, 'read only'),
    ('exclude_faulty', 'yes', 'read only, wrong type'),
]


@pytest.mark.parametrize('name, value, what', PARAMETER_CASES,
                         ids=[f'{n}={v!r}' for n, v, _ in PARAMETER_CASES])
def test_bad_parameters_are_refused_with_a_reason(estimator, name, value, what):
    node, feed = estimator
    old = get_parameter(feed.session, 'estimator', name)
    result = set_parameter(feed.session, 'estimator', name, value)
    assert not result.successful and result.reason
    assert get_parameter(feed.session, 'estimator', name) == old
    record('parameters', f'{name} := {value!r} ({what})', 1,
           f'refused: "{result.reason.splitlines()[0][:80]}"; old value {old!r} kept')


def start_fails(tmp_path, module, parameters, expected, case):
    log = tmp_path / f'{module.split(".")[-1]}.{re.sub(r"[^a-z]+", "_", case)}.log'
    with NodeProcess(module, str(log), parameters) as node:
        code = node.wait(STARTUP)
        text = node.log()
    assert code == 2, text
    assert expected in text, text
    assert 'Traceback' not in text
    fatal = [line for line in text.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1, text
    return fatal[0].split(']: ', 1)[-1]


def good_calibration_text(arm):
    with open(arm.calibration, encoding='utf-8') as f:
        return f.read()


def start_cases(arm, tmp_path):
    good = good_calibration_text(arm)
    no_inertials = re.sub(r'<inertial>.*?</inertial>', '', ARM_URDF.read_text(), flags=re.S)
    files = {
        'malformed.yaml': 'format: torque_calib_ros/calibration\nsensors: [\n',
        'truncated.yaml': good[:len(good) // 2],
        'version9.yaml': good.replace('version: 1', 'version: 9'),
        'python.yaml': '!!python/object/apply:os.system ["touch ' + str(tmp_path / 'pwned')
                       + '"]\n',
        'no_inertials.urdf': no_inertials,
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    (tmp_path / 'folder.yaml').mkdir()
    est = 'nodes.estimator'
    cal = 'nodes.calibrate'
    return [
        ('calibration file missing', est, {'calibration_file': str(tmp_path / 'none.yaml'),
                                           'urdf_file': str(ARM_URDF)}, 'none.yaml'),
        ('calibration file unreadable (a folder)', est,
         {'calibration_file': str(tmp_path / 'folder.yaml'), 'urdf_file': str(ARM_URDF)},
         'folder.yaml'),
        ('calibration YAML malformed', est, {'calibration_file': str(tmp_path / 'malformed.yaml'),
                                             'urdf_file': str(ARM_URDF)}, 'malformed.yaml'),
        ('calibration YAML truncated', est, {'calibration_file': str(tmp_path / 'truncated.yaml'),
                                             'urdf_file': str(ARM_URDF)}, 'truncated.yaml'),
        ('calibration YAML of another version', est,
         {'calibration_file': str(tmp_path / 'version9.yaml'), 'urdf_file': str(ARM_URDF)},
         'version 9 is not supported'),
        ('YAML that builds Python objects', est,
         {'calibration_file': str(tmp_path / 'python.yaml'), 'urdf_file': str(ARM_URDF)},
         'python.yaml'),
        ('URDF file missing', est, {'calibration_file': arm.calibration,
                                    'urdf_file': str(tmp_path / 'none.urdf')}, 'none.urdf'),
        ('URDF without inertials (calibration of the full URDF)', est,
         {'calibration_file': arm.calibration, 'urdf_file': str(tmp_path / 'no_inertials.urdf')},
         'another robot'),
        ('sensors file missing', cal, {'sensors_file': str(tmp_path / 'none.yaml'),
                                       'urdf_file': str(ARM_URDF),
                                       'output_file': str(tmp_path / 'c.yaml')}, 'none.yaml'),
        ('sensors file unreadable (a folder)', cal,
         {'sensors_file': str(tmp_path / 'folder.yaml'), 'urdf_file': str(ARM_URDF),
          'output_file': str(tmp_path / 'c.yaml')}, 'folder.yaml'),
        ('URDF file missing (calibrate)', cal, {'sensors_file': str(SENSORS),
                                                'urdf_file': str(tmp_path / 'none.urdf'),
                                                'output_file': str(tmp_path / 'c.yaml')},
         'none.urdf'),
    ]


def test_bad_files_at_start_are_one_error_and_exit_2(arm, tmp_path):
    for case, module, parameters, expected in start_cases(arm, tmp_path):
        line = start_fails(tmp_path, module, parameters, expected, case)
        record('files and start-up', case, 1, f'exit 2, one line: "{line[:90]}"')
    assert not (tmp_path / 'pwned').exists()


def test_a_urdf_without_inertials_calibrates_without_link_gravity(tmp_path):
    # Zero link masses: the links' weight is then simply absent from the model.
    urdf = tmp_path / 'no_inertials.urdf'
    urdf.write_text(re.sub(r'<inertial>.*?</inertial>', '', ARM_URDF.read_text(), flags=re.S))
    node = start_calibrate(tmp_path, urdf_file=str(urdf))
    with node:
        assert node.alive() and 'Traceback' not in node.log()
    record('files and start-up', 'URDF without inertials (calibrate node)', 1,
           'starts; the links weigh nothing in the model')


GRAVITY = list(mount_gravity(20.0))


def journal_with_samples(folder, count, name='journal.samples.csv'):
    """Return the path of a journal of `count` complete simulated samples."""
    robot = Robot.from_file(ARM_URDF, gravity=GRAVITY)
    layout = load_layout(SENSORS)
    rng = np.random.default_rng(11)
    arm = TruthArm(robot, layout, table1_sensors(0.01, rng))
    loads = [(0.0, (0.0, 0.0, 0.0))] + [(0.5, c) for c in CALIBRATION_BAR]
    samples = calibration_samples(arm, random_positions(robot, count // 3 + 1, rng), loads,
                                  rng)
    path = folder / name
    journal = SampleJournal(path, robot.joint_names, layout.names)
    for k in range(count):
        journal.append(samples.stamp[k], samples.load_kg[k], samples.load_com[k],
                       samples.positions[k], samples.readings[k])
    (folder / (name + '.meta.yaml')).write_text(f'gravity: {GRAVITY}\n')
    return path


def test_journal_cut_mid_write_resumes_every_complete_sample(tmp_path):
    path = journal_with_samples(tmp_path, 30)
    with open(path, 'a', encoding='utf-8') as f:
        f.write('12.5,0.5,0.1,0.0,0.0')   # a row cut mid-write, no newline
    node = start_calibrate(tmp_path, journal_file=str(path))
    with node:
        node.wait_for_log(r'resumed 30 samples from journal', WAIT)
    record('files and start-up', 'journal whose last line was cut mid-write', 1,
           'resumed all 30 complete samples; the cut line dropped')


def compute(session):
    client = session.node.create_client(Trigger, '/calibrate/compute')
    return session.call(client, Trigger.Request(), WAIT)


def compute_into(tmp_path, output_file):
    """Call ~/compute on a resumed journal of 60 samples; -> its answer (journal checked)."""
    path = journal_with_samples(tmp_path, 60)
    content = path.read_bytes()
    with Session('compute_probe') as session, start_calibrate(
            tmp_path, journal_file=str(path), output_file=str(output_file)) as node:
        node.wait_for_log('resumed 60 samples', WAIT)
        answer = compute(session)
        assert node.alive()
    assert path.read_bytes() == content
    return answer


def test_unwritable_output_path_answers_the_reason(tmp_path):
    answer = compute_into(tmp_path, tmp_path / 'no' / 'such' / 'folder' / 'cal.yaml')
    assert not answer.success and 'No such file or directory' in answer.message
    record('files and start-up', 'unwritable output path', 1,
           f'~/compute answers "{answer.message[:70]}"; journal intact')


@pytest.fixture
def full_disk(tmp_path):
    """Mount a 64 KiB tmpfs (skipped where mounting is not allowed)."""
    mount = tmp_path / 'full'
    mount.mkdir()
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=64k', 'tmpfs', str(mount)],
                          capture_output=True)
    if done.returncode != 0:
        pytest.skip('cannot mount a small tmpfs here (needs root): full disk not tried')
    try:
        yield mount
    finally:
        subprocess.run(['umount', str(mount)], capture_output=True)


def test_full_disk_keeps_the_previous_calibration(arm, tmp_path, full_disk):
    previous = full_disk / 'cal.yaml'
    shutil.copy(arm.calibration, previous)
    kept = previous.read_bytes()
    try:
        with open(full_disk / 'filler', 'wb') as f:
            while True:
                f.write(b'\0' * 1024)
                f.flush()
    except OSError:
        pass   # the disk is full
    answer = compute_into(tmp_path, previous)
    assert not answer.success and 'No space left on device' in answer.message
    assert previous.read_bytes() == kept
    assert [p.name for p in full_disk.iterdir() if p.name.startswith('.')] == []
    record('files and start-up', 'full disk at ~/compute', 1,
           f'answers "{answer.message[:60]}"; previous calibration and journal intact')


def test_inputs_stop_and_come_back(arm, estimator):
    node, feed = estimator
    readings = arm.gauges(PUSH)
    alive_and_right(node, feed, arm)
    # Joint states stop: gauges alone give nothing.
    feed.session.spin_for(2 * STALE_TIMEOUT)
    lonely = []
    for _ in range(20):
        stamp = feed.now()
        feed.gauges(stamp, readings)
        lonely.append(time_message(stamp))
        feed.session.spin_for(0.02)
    assert not [m for m in feed.out if m.header.stamp in lonely]
    alive_and_right(node, feed, arm)
    record('processes', 'joint states stop and come back', 1,
           'no wrench while stale ("joint states are stale"), right again after')
    # Gauges stop: nothing comes, the diagnostics say so, and output resumes after.
    first = len(feed.diagnostics)
    for _ in range(int(1.5 / 0.02)):
        feed.joints(feed.now())
        feed.session.spin_for(0.02)

    def gauges_stale():
        return any(kv.key == 'stale_inputs' and 'gauges' in kv.value
                   for d in feed.diagnostics[first:] for s in d.status for kv in s.values)
    feed.session.spin_until(gauges_stale, WAIT, 'stale gauges in /diagnostics')
    alive_and_right(node, feed, arm)
    record('processes', 'gauges stop and come back', 1,
           'diagnostics "stale_inputs: gauges", right again after')


def test_estimator_restarted_under_load(arm, tmp_path):
    # In a namespace of its own: the campaign's other estimator shares the domain.
    with Session('restart_probe', namespace='/restart') as session:
        feed = None
        for attempt in range(2):
            log = tmp_path / f'estimator{attempt}.log'
            with NodeProcess('nodes.estimator', str(log), {
                    'calibration_file': arm.calibration, 'urdf_file': str(ARM_URDF),
                    'gauge_type': 'joint_state'}, ros_args=['-r', '__ns:=/restart']) as node:
                node.wait_for_log('wrench ON the tool', STARTUP)
                feed = feed or Feed(session, arm, 'joint_state')
                count = len(feed.out)
                msg = feed.wrench_for(arm.gauges(PUSH))
                assert force(msg) == pytest.approx(PUSH[:3], abs=TOLERANCE)
                for _ in range(200):   # under load: 500 Hz when the kill comes
                    feed.pair(arm.gauges(PUSH))
                    feed.session.spin_for(0.002)
                assert len(feed.out) > count
                node.stop(signal.SIGKILL)
    record('processes', 'estimator killed (SIGKILL) under load and restarted', 1,
           'the new process publishes the right wrench')


def test_calibrate_killed_mid_collection_loses_no_sample(tmp_path):
    with Session('operator') as session:
        op = Operator(session)
        node = start_calibrate(tmp_path, gravity=GRAVITY)
        try:
            op.connected()
            op.poses(3)
            node.wait_for_log(SAMPLE_LINE, WAIT, count=3)
            op.stream(0.25)   # still, mid-average of the 4th sample
        finally:
            node.stop(signal.SIGKILL)
        logged = len(re.findall(SAMPLE_LINE, node.log()))
        samples = read_samples(tmp_path / 'calibration.samples.csv', op.robot.joint_names,
                               op.layout.names)
        assert len(samples) == logged
        with start_calibrate(tmp_path, log='restarted.log', gravity=GRAVITY) as again:
            again.wait_for_log(rf'resumed {logged} samples from journal', WAIT)
    record('processes', 'calibrate killed (SIGKILL) mid-collection and restarted', 1,
           f'{logged} samples logged, {logged} resumed: none lost')
