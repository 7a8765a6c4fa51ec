"""
End to end over DDS: sim -> calibrate (auto capture) -> compute -> estimators -> ee_wrench.

The demo's own code path with fewer poses. The estimator nodes' force error against
sim/true_wrench must be within 1.5x of the core's offline estimate on the same recorded
joint states and gauges, still and while the arm sways; every ee_wrench's frame, stamp and
sign is checked.
"""
import numpy as np
import pytest

from torque_calib_ros.tools.demo.runner import Demo
from torque_calib_ros.tools.demo.settings import NODES
from torque_calib_ros.tools.demo.tables import format_table

pytestmark = pytest.mark.ros

POSES_PER_LOAD = 15
VALIDATION_POSES = 4      # pushes along tool x, y, z, then one random direction
MOVING_POSES = 1          # per speed, after one sway without contact
TIME_LIMIT = 200.0        # s
RATIO = 1.5
PUSHING = 1.0             # N: ticks with at least this true force count for the sign check


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo')
    lines = []
    run = Demo(str(out), POSES_PER_LOAD, VALIDATION_POSES, seed=1, time_limit=TIME_LIMIT,
               say=lines.append, moving_poses=MOVING_POSES)
    try:
        result = run.run()
    finally:
        run.stop_all()
    return run, result, lines


def test_auto_capture_fed_the_calibration(demo):
    run, result, lines = demo
    # One per dwell; one more if the node sampled the start pose before the first load.
    assert 3 * POSES_PER_LOAD <= result['calibration'].samples <= 3 * POSES_PER_LOAD + 1
    assert all(s.identifiable for s in result['calibration'].sensors)
    assert any('calibrate: sample 30 (load 0.50 kg)' in line for line in lines)


@pytest.mark.parametrize('node', sorted(NODES))
def test_node_error_within_1_5x_of_the_offline_estimate(demo, node):
    run, result, lines = demo
    assert result['phases'] == ['still', 'moving 0.5', 'moving 1']
    online, offline = result['online'][node], result['offline'][NODES[node]]
    for phase in result['phases']:
        assert online[phase]['ticks'] > 500
        assert online[phase]['rms'] <= RATIO * offline[phase]['rms'], phase


def test_the_static_estimator_reads_the_motion_as_contact(demo):
    run, result, lines = demo
    full, static = result['online']['compliance'], result['online']['compliance_static']
    for phase in ('moving 0.5', 'moving 1'):
        assert static[phase]['phantom'] > 5 * full[phase]['phantom']


def test_every_ee_wrench_in_tool0_stamped_as_its_gauge_sample(demo):
    run, result, lines = demo
    recorder = result['recorder']
    for model in NODES:
        outputs = recorder.outputs[model]
        assert outputs
        assert {frame for _, _, frame, _ in outputs} == {'tool0'}
        matched = sum(t in recorder.gauges for t, _, _, _ in outputs)
        assert matched >= 0.95 * len(outputs)   # the rest: gauges this probe did not hear
        assert result['rates'][model]['rate'] > 0.9 * result['rates'][model]['gauge_rate']


def test_pushes_come_out_with_their_sign(demo):
    """The compliance model's ee_wrench points along every push, +z on tool z included."""
    run, result, lines = demo
    recorder = result['recorder']
    pairs = [(np.asarray(w[:3]), np.asarray(recorder.truth[t][:3]))
             for t, w, _, _ in recorder.outputs['compliance'] if t in recorder.truth]
    pushed = [(w, f) for w, f in pairs if np.linalg.norm(f) > PUSHING]
    assert len(pushed) > 100
    cosines = [w @ f / np.linalg.norm(w) / np.linalg.norm(f) for w, f in pushed]
    assert min(cosines) > 0.9
    plus_z = [(w, f) for w, f in pushed if f[2] > PUSHING]
    assert plus_z and all(w[2] > 0 for w, _ in plus_z)


def test_the_table_names_every_model(demo):
    run, result, lines = demo
    table = format_table(result)
    for words in ('naive', 'paper: actual sensing frame', 'compliance', 'ee_wrench/s',
                  '0.5 rad/s offline', '1 rad/s offline', 'Phantom force'):
        assert words in table
