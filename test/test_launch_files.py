"""The launch files as data: executables, parameters and arguments all exist and are used."""
import os
import re
import runpy
import xml.etree.ElementTree as ElementTree

from conftest import ROOT
import pytest
import setuptools

from torque_calib_ros.nodes import calibrate_parameters, estimator, sim

PACKAGE = 'torque_calib_ros'
LAUNCH_FILES = sorted((ROOT / 'launch').glob('*.launch.xml'))
NODE_PARAMETERS = {'estimator': estimator.parameters(),
                   'calibrate': calibrate_parameters.parameters(), 'sim': sim.parameters()}
# What the nodes subscribe to, by relative name: the topics a launch file may remap.
REMAPPABLE = {'estimator': {'gauges', 'joint_states', 'robot_description'},
              'calibrate': {'gauges', 'joint_states', 'robot_description'}, 'sim': set()}
VAR = re.compile(r'\$\(var ([\w-]+)\)')
SHARE = re.compile(r'\$\(find-pkg-share ' + PACKAGE + r'\)/([^"]+)')


@pytest.fixture(scope='module')
def setup_arguments():
    """Capture what setup.py passes to setup(), run from the source tree."""
    captured = {}
    original, cwd = setuptools.setup, os.getcwd()
    setuptools.setup = lambda **kwargs: captured.update(kwargs)
    try:
        os.chdir(ROOT)
        runpy.run_path(str(ROOT / 'setup.py'))
    finally:
        os.chdir(cwd)
        setuptools.setup = original
    return captured


@pytest.fixture(scope='module')
def executables(setup_arguments):
    return {line.split('=')[0].strip()
            for line in setup_arguments['entry_points']['console_scripts']}


def problems(text, executables):
    """Everything wrong with one launch file, in words (empty when it is right)."""
    root = ElementTree.fromstring(text)
    found = []
    for node in root.iter('node'):
        executable = node.get('exec')
        if (node.get('pkg') != PACKAGE or executable not in executables
                or executable not in NODE_PARAMETERS):
            found.append(f'{node.get("pkg")} {executable}: not an installed node executable')
            continue
        declared = {s.name for s in NODE_PARAMETERS[executable]}
        found += [f'{executable} has no parameter {p.get("name")}' for p in node.iter('param')
                  if p.get('from') is None and p.get('name') not in declared]
        found += [f'{executable} does not subscribe to {r.get("from")}'
                  for r in node.iter('remap') if r.get('from') not in REMAPPABLE[executable]]
    args = [a.get('name') for a in root.iter('arg')]
    used = set(VAR.findall(text))
    found += [f'argument {a} is not used' for a in sorted(set(args) - used)]
    found += [f'$(var {a}) is not declared' for a in sorted(used - set(args))]
    found += [f'argument {a.get("name")} has no description' for a in root.iter('arg')
              if not a.get('description')]
    found += [f'no package file {f}' for f in SHARE.findall(text) if not (ROOT / f).is_file()]
    return found


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_is_consistent(path, executables):
    text = path.read_text(encoding='utf-8')
    assert problems(text, executables) == []
    root = ElementTree.fromstring(text)
    assert 'namespace' in [a.get('name') for a in root.iter('arg')]
    assert list(root.iter('param'))


def test_the_check_finds_what_is_wrong(executables):
    bad = ('<launch><arg name="unused" description="x"/><arg name="nodoc"/>'
           '<node pkg="torque_calib_ros" exec="estimator" namespace="$(var nodoc)">'
           '<param name="payload_weight" value="$(var typo)"/>'
           '<param from="$(find-pkg-share torque_calib_ros)/config/missing.yaml"/>'
           '<remap from="wrench" to="x"/></node>'
           '<node pkg="torque_calib_ros" exec="estimate"/></launch>')
    assert problems(bad, executables) == [
        'estimator has no parameter payload_weight', 'estimator does not subscribe to wrench',
        'torque_calib_ros estimate: not an installed node executable',
        'argument unused is not used', '$(var typo) is not declared',
        'argument nodoc has no description',
        'no package file config/missing.yaml']


def test_there_are_the_three_launch_files_and_they_are_installed(setup_arguments):
    assert [p.name for p in LAUNCH_FILES] == [
        'calibrate.launch.xml', 'estimator.launch.xml', 'sim_demo.launch.xml']
    installed = dict(setup_arguments['data_files'])
    assert installed[f'share/{PACKAGE}/launch'] == [f'launch/{p.name}' for p in LAUNCH_FILES]
    assert {'config/estimator.params.yaml', 'config/calibrate.params.yaml'} <= set(
        installed[f'share/{PACKAGE}/config'])
