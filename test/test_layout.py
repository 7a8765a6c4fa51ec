"""The layers stay apart: rclpy only in nodes/ and tools/; core/ and sim/ never import them."""
import pathlib
import re

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / 'torque_calib_ros'
ROS_LAYERS = ('nodes', 'tools')
IMPORTS_RCLPY = re.compile(r'^\s*(import rclpy|from rclpy)', re.M)
IMPORTS_LAYER = re.compile(r'^\s*(?:from|import) torque_calib_ros\.(\w+)', re.M)
# What each layer may import from the package (itself always).
MAY_IMPORT = {'core': {'core'}, 'sim': {'core', 'sim'}, 'nodes': {'core', 'sim', 'nodes'},
              'tools': {'core', 'sim', 'nodes', 'tools'}}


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


def test_rclpy_is_imported_only_under_nodes_and_tools():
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
