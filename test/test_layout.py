"""
The layers stay apart and the rooms stack: rclpy only in nodes/, tools/ and harness/.

Layers: core < sim < nodes < tools < harness. Inside core/ the rooms stack as its docstring
says (model < sensor_model < estimation < files < monitoring < contact < calibration <
identification < session, errors.py and compiled.py beneath all); nodes/plumbing/ is
plumbing below the node modules.
"""
import pathlib
import re

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / 'torque_calib_ros'
ROS_LAYERS = ('nodes', 'tools', 'harness')
IMPORTS_RCLPY = re.compile(r'^\s*(import rclpy|from rclpy)', re.M)
IMPORTS_LAYER = re.compile(r'^\s*(?:from|import) torque_calib_ros\.(\w+)', re.M)
# What each layer may import from the package (itself always).
MAY_IMPORT = {'core': {'core'}, 'sim': {'core', 'sim'}, 'nodes': {'core', 'sim', 'nodes'},
              'tools': {'core', 'sim', 'nodes', 'tools'},
              'harness': {'core', 'sim', 'nodes', 'tools', 'harness'}}
# core's rooms, bottom first: each may import errors.py, compiled.py (how its kernels are
# compiled), itself and the rooms before it.
CORE_ROOMS = ('model', 'sensor_model', 'estimation', 'files', 'monitoring', 'contact',
              'calibration', 'identification', 'session')
IMPORTS_ROOM = re.compile(r'^\s*(?:from|import) torque_calib_ros\.(\w+)\.(\w+)', re.M)
# A folder a reader can take in at a glance.
MAX_MODULES = 12


def layer_of(path):
    parts = path.relative_to(PACKAGE).parts
    return parts[0] if len(parts) > 1 else None


def sources():
    return sorted(PACKAGE.rglob('*.py'))


def files_importing_rclpy(paths):
    return [p for p in paths if IMPORTS_RCLPY.search(p.read_text(encoding='utf-8'))]


def test_every_module_is_in_a_layer():
    loose = [p.name for p in sources() if layer_of(p) is None]
    assert sorted(loose) == ['__init__.py', '__main__.py']
    assert {layer_of(p) for p in sources()} - {None} == set(MAY_IMPORT)


def test_rclpy_is_imported_only_under_nodes_tools_and_harness():
    found = files_importing_rclpy(sources())
    assert found, 'the nodes import rclpy: the check itself is broken'
    outside = [str(p.relative_to(PACKAGE)) for p in found if layer_of(p) not in ROS_LAYERS]
    assert outside == []


def test_the_rclpy_check_can_fail(tmp_path):
    stray = tmp_path / 'core' / 'stray.py'
    stray.parent.mkdir()
    stray.write_text('"""x."""\nfrom rclpy.node import Node\n')
    assert files_importing_rclpy([stray]) == [stray]


@pytest.mark.parametrize('layer', sorted(MAY_IMPORT))
def test_layers_import_only_the_layers_below(layer):
    wrong = []
    for path in (PACKAGE / layer).rglob('*.py'):
        used = set(IMPORTS_LAYER.findall(path.read_text(encoding='utf-8')))
        wrong += [f'{path.relative_to(PACKAGE)} imports {u}' for u in used - MAY_IMPORT[layer]]
    assert wrong == []


def room_imports(path):
    """(layer, room) of each package module that `path` imports."""
    return set(IMPORTS_ROOM.findall(path.read_text(encoding='utf-8')))


@pytest.mark.parametrize('room', CORE_ROOMS)
def test_core_rooms_import_only_the_rooms_below(room):
    allowed = set(CORE_ROOMS[:CORE_ROOMS.index(room) + 1]) | {'errors', 'compiled'}
    wrong = []
    for path in (PACKAGE / 'core' / room).rglob('*.py'):
        used = {r for layer, r in room_imports(path) if layer == 'core'}
        wrong += [f'{path.relative_to(PACKAGE)} imports core.{u}' for u in used - allowed]
    assert wrong == []


def test_every_core_module_is_in_a_room():
    loose = sorted(p.name for p in (PACKAGE / 'core').glob('*.py'))
    assert loose == ['__init__.py', 'compiled.py', 'errors.py']
    rooms = {p.name for p in (PACKAGE / 'core').iterdir() if p.is_dir()} - {'__pycache__'}
    assert rooms == set(CORE_ROOMS)


def test_the_nodes_plumbing_imports_no_node():
    wrong = []
    for path in (PACKAGE / 'nodes' / 'plumbing').rglob('*.py'):
        used = {r for layer, r in room_imports(path) if layer == 'nodes'}
        wrong += [f'{path.relative_to(PACKAGE)} imports nodes.{u}' for u in used - {'plumbing'}]
    assert wrong == []


def test_folders_are_small_and_say_what_they_hold():
    for folder in [p.parent for p in PACKAGE.rglob('*/__init__.py')]:
        modules = [p for p in folder.glob('*.py') if p.name != '__init__.py']
        assert len(modules) <= MAX_MODULES, f'{folder.relative_to(PACKAGE)}: {len(modules)}'
        doc = (folder / '__init__.py').read_text(encoding='utf-8')
        assert doc.startswith('"""') and 'import' in doc, folder   # what it may import


def test_the_room_check_can_fail(tmp_path):
    stray = tmp_path / 'model' / 'stray.py'
    stray.parent.mkdir()
    stray.write_text('"""x."""\nfrom torque_calib_ros.core.files.samples import Samples\n')
    assert room_imports(stray) == {('core', 'files')}
