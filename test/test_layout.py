"""
The layers stay apart and the rooms stack: rclpy only in nodes/, tools/ and harness/.

Layers: core < sim < nodes < tools < harness. Inside core/ the rooms stack as its docstring
says (model < sensor_model < estimation < files < monitoring < contact < calibration <
identification < session, errors.py, compiled.py and forked.py beneath all); nodes/plumbing/ is
plumbing below the node modules.

Issue 27 adds the sizes (no class over 150 lines, no function over 80), no reach into
another object's private attributes, and one home for each of these facts: the still-period
averager, the pairing of gauges with joint states, the force RMS.
"""
import ast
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
# compiled), forked.py (how independent fits share the cores), itself and the rooms before it.
CORE_ROOMS = ('model', 'sensor_model', 'estimation', 'files', 'monitoring', 'contact',
              'calibration', 'identification', 'session')
IMPORTS_ROOM = re.compile(r'^\s*(?:from|import) torque_calib_ros\.(\w+)\.(\w+)', re.M)
# A folder a reader can take in at a glance.
MAX_MODULES = 12
# A class or a function a reader can take in at a glance [lines, docstring included].
MAX_CLASS_LINES = 150
MAX_FUNCTION_LINES = 80
# One leading underscore: private to its object (or module). namedtuple's public API and
# what self, cls and super() reach are not another object's.
PRIVATE = re.compile(r'^_(?!_)')
NAMEDTUPLE_API = {'_asdict', '_field_defaults', '_fields', '_make', '_replace'}
OWN = ('self', 'cls')
# What sums or averages values (np.mean, sum, ...) and what a force RMS may be named after.
AGGREGATES = {'mean', 'nanmean', 'sum', 'nansum', 'average'}
FORCE_WORDS = re.compile(r'force(?!_only)|phantom|wrench|error', re.I)
SEARCHES = {'bisect', 'bisect_left', 'bisect_right', 'searchsorted'}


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
    allowed = set(CORE_ROOMS[:CORE_ROOMS.index(room) + 1]) | {'errors', 'compiled', 'forked'}
    wrong = []
    for path in (PACKAGE / 'core' / room).rglob('*.py'):
        used = {r for layer, r in room_imports(path) if layer == 'core'}
        wrong += [f'{path.relative_to(PACKAGE)} imports core.{u}' for u in used - allowed]
    assert wrong == []


def test_every_core_module_is_in_a_room():
    loose = sorted(p.name for p in (PACKAGE / 'core').glob('*.py'))
    assert loose == ['__init__.py', 'compiled.py', 'errors.py', 'forked.py']
    rooms = {p.name for p in (PACKAGE / 'core').iterdir() if p.is_dir()} - {'__pycache__'}
    assert rooms == set(CORE_ROOMS)


def test_the_nodes_plumbing_imports_no_node():
    wrong = []
    for path in (PACKAGE / 'nodes' / 'plumbing').rglob('*.py'):
        used = {r for layer, r in room_imports(path) if layer == 'nodes'}
        wrong += [f'{path.relative_to(PACKAGE)} imports nodes.{u}' for u in used - {'plumbing'}]
    assert wrong == []


def test_the_offline_commands_import_no_node_module():
    # The command line (and what it replays through) runs without the nodes: their
    # defaults and readers live in core. Only the demo, which starts nodes, may.
    offline = [p for p in (PACKAGE / 'tools').rglob('*.py') if 'demo' not in p.parts]
    assert len(offline) > 10
    wrong = [str(p.relative_to(PACKAGE)) for p in offline
             if any(layer == 'nodes' for layer, _ in room_imports(p))]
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


def shown(path):
    """Name `path` as a failure message does: from the package, else in full."""
    try:
        return str(path.relative_to(PACKAGE))
    except ValueError:
        return str(path)


def parsed(path):
    return ast.parse(path.read_text(encoding='utf-8'), filename=str(path))


def called(node):
    """Return the name a call calls (f or x.f), or None when `node` is no such call."""
    if not isinstance(node, ast.Call):
        return None
    func = node.func
    return (func.id if isinstance(func, ast.Name)
            else func.attr if isinstance(func, ast.Attribute) else None)


def functions(tree):
    return [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]


def oversized(paths):
    """'path:line kind name: N lines' of each class and function longer than its limit."""
    found = []
    for path in paths:
        for node in ast.walk(parsed(path)):
            if isinstance(node, ast.ClassDef):
                kind, limit = 'class', MAX_CLASS_LINES
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                kind, limit = 'def', MAX_FUNCTION_LINES
            else:
                continue
            lines = node.end_lineno - node.lineno + 1
            if lines > limit:
                found.append(f'{shown(path)}:{node.lineno} {kind} {node.name}: {lines} lines '
                             f'(at most {limit})')
    return found


def is_own(owner):
    """Whether `owner` (what an attribute is read on) is the object itself: self, super()."""
    return ((isinstance(owner, ast.Name) and owner.id in OWN)
            or called(owner) == 'super')


def private_reaches(paths):
    """'path:line expression' of each use of another object's one-underscore attribute."""
    found = []
    for path in paths:
        for node in ast.walk(parsed(path)):
            if isinstance(node, ast.Attribute):
                name, owner = node.attr, node.value
            elif (called(node) in ('getattr', 'setattr', 'hasattr', 'delattr')
                  and isinstance(node.func, ast.Name) and len(node.args) >= 2
                  and isinstance(node.args[1], ast.Constant)
                  and isinstance(node.args[1].value, str)):
                name, owner = node.args[1].value, node.args[0]
            else:
                continue
            if PRIVATE.match(name) and name not in NAMEDTUPLE_API and not is_own(owner):
                found.append(f'{shown(path)}:{node.lineno} {ast.unparse(node)}')
    return found


def test_no_class_or_function_is_too_long():
    found = oversized(sources())
    assert found == [], 'too long (issue 27):\n' + '\n'.join(found)


def test_the_size_check_can_fail(tmp_path):
    stray = tmp_path / 'stray.py'
    body = ''.join(f'    x{k} = {k}\n' for k in range(MAX_FUNCTION_LINES))
    stray.write_text(f'"""x."""\n\n\ndef long():\n{body}\n\nclass Long:\n'
                     + ''.join(f'    y{k} = {k}\n' for k in range(MAX_CLASS_LINES)))
    assert [f.split(' ', 1)[1] for f in oversized([stray])] == [
        f'def long: {MAX_FUNCTION_LINES + 1} lines (at most {MAX_FUNCTION_LINES})',
        f'class Long: {MAX_CLASS_LINES + 1} lines (at most {MAX_CLASS_LINES})']


def test_no_module_reaches_into_another_objects_private_attributes():
    found = private_reaches(sources())
    assert found == [], ("another object's private attribute (give it a public name):\n"
                         + '\n'.join(found))


def test_the_private_reach_check_can_fail(tmp_path):
    stray = tmp_path / 'stray.py'
    stray.write_text('"""x."""\n\n\nclass A(B):\n    def f(self, other):\n'
                     '        self._own = cls._own = super()._own = other._replace()\n'
                     '        return other._scale, self.b._c, getattr(other, "_d"), mod._f()\n')
    assert [f.split(' ', 1)[1] for f in private_reaches([stray])] == [
        'other._scale', 'self.b._c', "getattr(other, '_d')", 'mod._f']


def aggregates(node, word):
    """Whether `node` sums or averages something named with `word` (+=, mean, sum)."""
    if isinstance(node, ast.AugAssign) and isinstance(node.op, ast.Add):
        return word in ast.unparse(node.target)
    if isinstance(node, ast.keyword):   # positions=np.mean(...)
        return word in (node.arg or '') and called(node.value) in AGGREGATES
    if isinstance(node, ast.Assign) and called(node.value) in AGGREGATES:
        return any(word in ast.unparse(t) for t in node.targets)
    return called(node) in AGGREGATES and word in ast.unparse(node)


def averagers(paths):
    """'path name' of each module-level class or function averaging positions and readings."""
    found = []
    for path in paths:
        for unit in parsed(path).body:
            if not isinstance(unit, (ast.ClassDef, ast.FunctionDef)):
                continue
            nodes = list(ast.walk(unit))
            if all(any(aggregates(n, word) for n in nodes) for word in ('position', 'reading')):
                found.append(f'{shown(path)} {unit.name}')
    return found


def nearest_stamp_pairings(paths):
    """
    'path name' of each function pairing by the nearest stamp: joint states with gauges.

    A |t_a - t_b| with a search (bisect, searchsorted), a min over such gaps, or a running
    best gap, in a function that speaks of joints and of stamps or times.
    """
    found = []
    for path in paths:
        for function in functions(parsed(path)):
            text = ast.unparse(function)
            if 'joint' not in text or not re.search(r'stamp|time', text):
                continue
            nodes = list(ast.walk(function))
            gap = any(called(n) == 'abs' and n.args and isinstance(n.args[0], ast.BinOp)
                      and isinstance(n.args[0].op, ast.Sub) for n in nodes)
            nearest = any(called(n) in SEARCHES
                          or (called(n) in ('min', 'argmin') and 'abs(' in ast.unparse(n))
                          or (isinstance(n, ast.Compare) and isinstance(n.ops[-1], ast.Lt)
                              and re.search(r'best|nearest', ast.unparse(n.comparators[-1])))
                          for n in nodes)
            if gap and nearest:
                found.append(f'{shown(path)} {function.name}')
    return found


def is_root_mean_square(node):
    return called(node) == 'sqrt' and bool(node.args) and called(node.args[0]) in (
        'mean', 'nanmean')


def force_rms_definitions(paths):
    """
    'path name' of each function that computes a force RMS itself: sqrt(mean(...)).

    Where the function is named after forces (errors, phantoms, wrenches) or what it
    squares is; and a module's own RMS helper called on such a thing.
    """
    found = []
    for path in paths:
        tree = parsed(path)
        helpers = set()
        for function in functions(tree):
            for node in ast.walk(function):
                if is_root_mean_square(node):
                    helpers.add(function.name)
                    if (FORCE_WORDS.search(function.name)
                            or FORCE_WORDS.search(ast.unparse(node.args[0]))):
                        found.append(f'{shown(path)} {function.name}')
        for node in ast.walk(tree):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id in helpers
                    and any(FORCE_WORDS.search(ast.unparse(a)) for a in node.args)):
                found.append(f'{shown(path)} {node.func.id}')
    return sorted(set(found))


@pytest.mark.parametrize('fact, finder', [
    ('still-period averager (positions and readings summed over a still period)', averagers),
    ('pairing of gauges with joint states by the nearest stamp', nearest_stamp_pairings),
    ('force RMS definition (sqrt(mean(...)) of force errors)', force_rms_definitions)])
def test_each_fact_has_one_home(fact, finder):
    found = finder(sources())
    assert len(found) == 1, f'{len(found)} homes of the {fact}, want one:\n' + '\n'.join(found)


def test_the_one_home_checks_can_fail(tmp_path):
    twin = tmp_path / 'twin.py'
    twin.write_text('''"""x."""


class Sums:
    def add(self, positions, readings):
        self.positions += positions
        self.readings += readings


def means(items):
    return Sample(positions=np.mean([i[0] for i in items], axis=0),
                  readings=np.mean([i[1] for i in items], axis=0))


def pair(joints, gauges, joint_times, max_sync_error):
    for t, reading in gauges:
        i = bisect_left(joint_times, t)
        near = min((i - 1, i), key=lambda j: abs(joint_times[j] - t))


def nearest(ring, gauge_stamp, joint):
    best, best_gap = None, math.inf
    for s in ring:
        gap = abs(s.stamp - gauge_stamp)
        if gap < best_gap:
            best, best_gap = s, gap


def force_error(errors):
    return float(np.sqrt(np.mean(np.square(errors))))


def _rms(x):
    return math.sqrt(np.mean(np.square(x)))


def report(wrench, truth, residual):
    return _rms(wrench - truth), _rms(residual)
''')
    names = [f.split(' ')[1] for f in averagers([twin])]
    assert names == ['Sums', 'means']
    assert [f.split(' ')[1] for f in nearest_stamp_pairings([twin])] == ['pair', 'nearest']
    assert [f.split(' ')[1] for f in force_rms_definitions([twin])] == ['_rms', 'force_error']
