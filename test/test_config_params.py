"""The parameter files in config/: every declared parameter with its default; ROS reads them."""
from conftest import ARM_URDF, ROOT, SENSORS
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import parameter_value_to_python

from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.nodes import calibrate_parameters, estimator
from torque_calib_ros.sim.truth import table1_sensors, TruthArm
from torque_calib_ros.tools.demo.processes import NodeProcess, Session
import yaml

STARTUP = 30.0
WAIT = 10.0
FILES = {'estimator': ROOT / 'config' / 'estimator.params.yaml',
         'calibrate': ROOT / 'config' / 'calibrate.params.yaml'}
SPECS = {'estimator': estimator.parameters(),
         'calibrate': calibrate_parameters.parameters()}
# Listed commented out: its default comes from the calibration file.
COMMENTED = {'estimator': {'link_gravity'}, 'calibrate': set()}


def file_values(node):
    doc = yaml.safe_load(FILES[node].read_text(encoding='utf-8'))
    assert list(doc) == ['/**'] and list(doc['/**']) == ['ros__parameters']
    return doc['/**']['ros__parameters']


@pytest.mark.parametrize('node', sorted(FILES))
def test_the_file_lists_exactly_the_declared_parameters_with_their_defaults(node):
    values = file_values(node)
    declared = {s.name: s.default for s in SPECS[node]}
    assert set(values) == set(declared) - COMMENTED[node]
    assert values == {name: declared[name] for name in values}
    text = FILES[node].read_text(encoding='utf-8')
    for name in COMMENTED[node]:
        assert f'    # {name}: ' in text
    # Every parameter has a comment line right above it.
    lines = text.splitlines()
    for k, line in enumerate(lines):
        if line.startswith('    ') and not line.startswith('    #'):
            assert lines[k - 1].startswith('    # '), line


@pytest.fixture(scope='module')
def calibration(tmp_path_factory):
    path = tmp_path_factory.mktemp('params') / 'oracle.yaml'
    truth = TruthArm(Robot.from_file(ARM_URDF), load_layout(SENSORS),
                     table1_sensors(0.01, np.random.default_rng(3)))
    write_calibration(str(path), truth.oracle_calibration())
    return str(path)


def read_back(session, node, names):
    client = session.node.create_client(GetParameters, f'/{node}/get_parameters')
    answer = session.call(client, GetParameters.Request(names=names), WAIT)
    return dict(zip(names, (parameter_value_to_python(v) for v in answer.values)))


@pytest.mark.ros
@pytest.mark.parametrize('node', sorted(FILES))
def test_a_node_started_with_the_file_reads_it(node, calibration, tmp_path):
    values = file_values(node)
    required = ({'calibration_file': calibration} if node == 'estimator'
                else {'sensors_file': str(SENSORS), 'output_file': str(tmp_path / 'c.yaml')})
    # A copy with the required values and one more changed, so the file is seen to be used.
    changed = dict(values, **required)
    changed.update({'stale_timeout': 0.25} if node == 'estimator' else {'still_time': 0.75})
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': changed}}))
    with NodeProcess(f'nodes.{node}', str(tmp_path / f'{node}.log'),
                     ros_args=['--params-file', str(path)]) as process, \
            Session(f'probe_params_{node}') as session:
        process.wait_for_log('waiting for the URDF on topic robot_description', STARTUP)
        got = read_back(session, node, sorted(changed))
    assert got == changed
    assert 'Traceback' not in process.log()
