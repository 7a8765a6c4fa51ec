"""
Docs that cannot drift (issue 27): what README.md, docs/*.md and the docstrings name exists.

Three checks, each with a twin on made-up text that shows it can fail:

- every repository path (`core/estimation/stream.py`, `test/test_x.py`, `scripts/x`,
  `docs/x.md`, ...), every dotted module path (`torque_calib_ros.core.x.y`, `core.x.y`),
  every `module.name` of a package module and every `Class.method` of a package class that
  README.md and docs/*.md name exists; so do the names a table cell quotes after a module
  (`core/model/robot.py` `LoadModel.evaluate`);
- README's layout table names every module of core/ (its `__init__.py` files aside) in
  its room, and no module that does not exist;
- every docstring under torque_calib_ros/ that names a dotted path, a repository file path,
  a `module.name` or a `Class.method` of the package names one that exists.

A one-word module's `module.name` (`dynamics.note`, `report.independent`) is taken for a
YAML key unless the name is a class or a constant; the sim node's topics (`sim/phase`) and
the files' schema names (`format: torque_calib_ros/poses`) are not paths.

The patterns are deliberately broad: a name that resolves nowhere fails, and the failure
lists every such name with where it was found. The checks read the tree as it is when
they run (nothing is imported: modules are read with ast).
"""
import ast
import functools
import os
import pathlib
import re

REPO = pathlib.Path(__file__).resolve().parents[1]
PACKAGE_NAME = 'torque_calib_ros'
# Folders a path may start with, and the folder it is relative to ('' = the repository).
ROOTS = {'torque_calib_ros': '', 'test': '', 'scripts': '', 'config': '', 'urdf': '',
         'docs': '', 'launch': '', 'resource': '',
         'core': PACKAGE_NAME, 'nodes': PACKAGE_NAME, 'tools': PACKAGE_NAME,
         'harness': PACKAGE_NAME, 'sim': PACKAGE_NAME}
# File name endings that make a word a file name.
FILE_EXTENSIONS = ('py', 'md', 'yaml', 'yml', 'xml', 'urdf', 'csv', 'sh', 'txt', 'cfg',
                   'ini', 'json', 'png', 'mcap', 'db3', 'toml', 'html', 'launch', 'srdf')
# A path from one of ROOTS: `core/model/robot.py`, `scripts/demo`, `config/example/`.
ROOTED_PATH = re.compile(
    r'(?<![\w./~$<>:-])((?:%s)/[\w./-]*)' % '|'.join(sorted(ROOTS, key=len, reverse=True)))
# A relative path with a file name: `files/report.py`, `plumbing/qos.py`.
RELATIVE_PATH = re.compile(r'(?<![\w./~$<>:-])((?:[A-Za-z_][\w-]*/)+[\w-]+\.(?:py|md))\b')
# A bare module or document name: `small_linalg.py`, `reliability.md`.
BARE_FILE = re.compile(r'(?<![\w./~$<>:-])([A-Za-z_][\w-]*\.(?:py|md))\b(?![\w/-])')
# A dotted module path from the package or from core: `torque_calib_ros.core.x.y`,
# `core.monitoring.fault_monitor.FaultMonitor`.
DOTTED = re.compile(r'(?<![\w./~$<>:-])((?:torque_calib_ros|core)(?:\.[A-Za-z_]\w*)+)')
# `module.name` or `Class.name`, a word of identifiers joined by dots.
QUALIFIED = re.compile(r'(?<![\w./~$<>:-])([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+)')
# Names that look like paths and are not: the sim node's topics, the files' schema names.
NOT_PATHS = ('sim/true_wrench', 'sim/phase', 'sim/routine')
SCHEMA = re.compile(r'format: *$')
BACKTICKED = re.compile(r'`([^`\n]+)`')
CODE_NAME = re.compile(r'^[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*$')


class Tree:
    """The repository's files and the package's modules, read without importing them."""

    def __init__(self, repo):
        self.repo = pathlib.Path(repo)
        self.package = self.repo / PACKAGE_NAME
        self.modules = sorted(self.package.rglob('*.py'))
        self.by_name = {}
        for path in self.modules:
            if path.name != '__init__.py':
                self.by_name.setdefault(path.stem, []).append(path)
        self.files = set()
        for folder, subfolders, names in os.walk(self.repo):
            subfolders[:] = [d for d in subfolders if not d.startswith('.')
                             and d not in ('build', 'install', 'log', '__pycache__')]
            self.files.update(names)
        self.classes = {}
        for path in self.modules:
            for node in ast.walk(self.tree(path)):
                if isinstance(node, ast.ClassDef):
                    self.classes.setdefault(node.name, []).append(node)

    @functools.lru_cache(maxsize=None)
    def tree(self, path):
        try:
            return ast.parse(path.read_text(encoding='utf-8'))
        except (SyntaxError, UnicodeDecodeError, OSError):
            return ast.Module(body=[], type_ignores=[])

    # -- paths -----------------------------------------------------------------------
    def path_exists(self, text, bases=()):
        """Whether a path exists from its root, or else from one of bases."""
        text = text.rstrip('.,;:')
        first = text.split('/', 1)[0]
        candidates = []
        if first in ROOTS:
            candidates.append(self.repo / ROOTS[first] / text)
        candidates += [pathlib.Path(base) / text for base in bases]
        candidates += [self.repo / text, self.package / text, self.package / 'core' / text]
        return any(c.exists() for c in candidates)

    def file_exists(self, name):
        return name in self.files

    # -- names in modules ------------------------------------------------------------
    def class_has(self, node, name, seen=()):
        if name in _class_members(node):
            return True
        for base in node.bases:
            base_name = base.attr if isinstance(base, ast.Attribute) else getattr(base, 'id', '')
            if base_name not in self.classes:
                return True   # a class from outside the package: cannot tell, accept
            if base_name not in seen and any(
                    self.class_has(b, name, seen + (base_name,))
                    for b in self.classes[base_name]):
                return True
        return False

    def attributes_exist(self, path, parts):
        """Whether parts ('Class', 'method') are defined in the module at path."""
        if not parts:
            return True
        body = self.tree(path).body
        names = _defined_names(body)
        if parts[0] not in names:
            return False
        if len(parts) == 1:
            return True
        for node in body:
            if isinstance(node, ast.ClassDef) and node.name == parts[0]:
                return self.class_has(node, parts[1])
        return True   # an imported or assigned name: its attributes are not checked

    def dotted_exists(self, dotted):
        """Whether `torque_calib_ros.a.b.Name.attr` or `core.a.b` names something real."""
        parts = dotted.split('.')
        here = self.package if parts[0] == PACKAGE_NAME else self.package / 'core'
        module = here / '__init__.py'
        for k, part in enumerate(parts[1:], start=1):
            if (here / part / '__init__.py').exists():
                here, module = here / part, here / part / '__init__.py'
            elif (here / (part + '.py')).exists():
                return self.attributes_exist(here / (part + '.py'), parts[k + 1:])
            else:
                return self.attributes_exist(module, parts[k:])
        return True

    def qualified_exists(self, word):
        """
        Whether `module.name` (a package module's stem) or `Class.name` is defined.

        None when the word names neither a package module nor a package class (nothing to
        check).
        """
        parts = word.split('.')
        if parts[-1] in FILE_EXTENSIONS:
            return None
        if parts[0] in self.by_name and parts[0] not in ROOTS:
            if '_' not in parts[0] and not (parts[1][:1].isupper() or parts[1].isupper()):
                # `dynamics.note`, `report.independent`: a YAML key more likely than the
                # module; a one-word module is checked for its classes and constants only
                return None
            return any(self.attributes_exist(p, parts[1:]) for p in self.by_name[parts[0]])
        if parts[0][:1].isupper() and parts[0] in self.classes:
            return any(self.class_has(c, parts[1]) for c in self.classes[parts[0]])
        return None

    def suggestion(self, name):
        """' (now X?)': where a module of that name is today, for the failure message."""
        if ' in ' in name:
            return ''
        words = re.split(r'[./]', re.sub(r'\.py$', '', name.rstrip('.,;:')))
        for k in range(len(words) - 1, -1, -1):
            found = self.by_name.get(words[k], [])
            if len(found) == 1:
                module = found[0].relative_to(self.repo).with_suffix('')
                if '/' in name:
                    return ' (now %s.py?)' % module.as_posix()
                dotted = '.'.join(module.parts)
                if name.startswith('core.'):
                    dotted = dotted[len(PACKAGE_NAME) + 1:]
                rest = words[k + 1:]
                return ' (now %s?)' % '.'.join([dotted] + rest)
        return ''


def _defined_names(body):
    names = set()
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            for target in node.targets:
                names |= {n.id for n in ast.walk(target) if isinstance(n, ast.Name)}
        elif isinstance(node, (ast.AnnAssign, ast.AugAssign)):
            if isinstance(node.target, ast.Name):
                names.add(node.target.id)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split('.')[0] for a in node.names}
        elif isinstance(node, (ast.If, ast.Try, ast.With)):
            inner = list(getattr(node, 'body', [])) + list(getattr(node, 'orelse', []))
            inner += [n for h in getattr(node, 'handlers', []) for n in h.body]
            inner += list(getattr(node, 'finalbody', []))
            names |= _defined_names(inner)
    return names


def _class_members(node):
    members = _defined_names(node.body)
    for inner in ast.walk(node):   # self.x = ... in its methods
        if isinstance(inner, ast.Attribute) and isinstance(inner.ctx, ast.Store) \
                and isinstance(inner.value, ast.Name) and inner.value.id == 'self':
            members.add(inner.attr)
    return members


# -- what a text names -------------------------------------------------------------------
def missing_names(tree, text, bases=(), qualified=True):
    """Every path, dotted module path and qualified name in text that does not exist."""
    missing = []
    for match in ROOTED_PATH.finditer(text):
        if match.group(1).rstrip('.,;:') in NOT_PATHS or SCHEMA.search(text[:match.start()]):
            continue
        if not tree.path_exists(match.group(1), bases):
            missing.append(match.group(1).rstrip('.,;:'))
    for match in RELATIVE_PATH.finditer(text):
        if match.group(1).split('/', 1)[0] in ROOTS:
            continue
        if not tree.path_exists(match.group(1), bases):
            missing.append(match.group(1))
    for match in BARE_FILE.finditer(text):
        if not tree.file_exists(match.group(1)):
            missing.append(match.group(1))
    dotted_spans = []
    for match in DOTTED.finditer(text):
        dotted_spans.append(match.span(1))
        if not tree.dotted_exists(match.group(1)):
            missing.append(match.group(1))
    if qualified:
        for match in QUALIFIED.finditer(text):
            if any(a <= match.start(1) < b for a, b in dotted_spans):
                continue
            if tree.qualified_exists(match.group(1)) is False:
                missing.append(match.group(1))
    return missing


def missing_after_modules(tree, cell, bases=()):
    """
    Return the names a table cell quotes after a module that the module does not define.

    In `core/model/robot.py` `LoadModel.evaluate`, `Kinematics.wrench_maps` both are
    looked up in robot.py; a code name here is CamelCase, dotted, or has an underscore.
    """
    missing = []
    modules = []
    for span in BACKTICKED.findall(cell):
        span = span.strip()
        if span.endswith('.py') and ' ' not in span:
            modules = _resolve_modules(tree, span, bases)
            continue
        if not modules or not CODE_NAME.match(span):
            continue
        if '.' not in span and '_' not in span and not span[:1].isupper():
            continue
        if span.split('.')[-1] in FILE_EXTENSIONS:
            continue
        if not any(tree.attributes_exist(m, span.split('.')) for m in modules):
            missing.append('%s in %s' % (span, ', '.join(
                str(m.relative_to(tree.repo)) for m in modules)))
    return missing


def _resolve_modules(tree, span, bases):
    first = span.split('/', 1)[0]
    candidates = []
    if first in ROOTS:
        candidates.append(tree.repo / ROOTS[first] / span)
    candidates += [pathlib.Path(b) / span for b in bases]
    found = [c for c in candidates if c.is_file()]
    if not found and '/' not in span:
        found = tree.by_name.get(span[:-3], [])
    return found


def missing_in_markdown(tree, text, where):
    """Every missing name of a markdown text, as 'where:line: name'."""
    missing = []
    bases = [tree.repo / 'docs']
    for number, line in enumerate(text.splitlines(), start=1):
        names = missing_names(tree, line, bases)
        if line.lstrip().startswith('|'):
            for cell in line.split('|'):
                names += missing_after_modules(tree, cell, bases)
        missing += ['%s:%d: %s%s' % (where, number, name, tree.suggestion(name))
                    for name in names]
    return missing


# -- README's layout table ---------------------------------------------------------------
def layout_rows(text):
    """Return the layout table's rows (folder, cell), under '## Repository layout'."""
    section = text.split('## Repository layout', 1)[-1].split('\n## ', 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        if len(cells) >= 2:
            folder = BACKTICKED.findall(cells[0])
            if folder:
                rows.append((folder[0], ' | '.join(cells[1:])))
    return rows


def layout_core_modules(tree, text):
    """
    Return the core modules README's layout table names, each relative to its folder.

    Returns (named, stray): the paths under torque_calib_ros/core/ named in the rows of
    core and its rooms, and the names there that are no module in that folder.
    """
    named, stray = set(), []
    core = tree.package / 'core'
    for folder, cell in layout_rows(text):
        folder = folder.rstrip('/')
        if folder.startswith(PACKAGE_NAME + '/'):
            folder = folder[len(PACKAGE_NAME) + 1:]
        if folder != 'core' and not folder.startswith('core/'):
            continue
        base = tree.package / folder
        for span in BACKTICKED.findall(cell):
            for word in re.findall(r'[\w./-]+\.py\b', span):
                if word.startswith(('test/', 'scripts/')):
                    continue
                if word.startswith('core/'):
                    path = tree.package / word
                else:
                    path = base / word
                if path.is_file() and core in path.parents:
                    named.add(path.relative_to(core).as_posix())
                else:
                    stray.append('%s: %s' % (folder, word))
    return named, stray


def core_modules(tree):
    core = tree.package / 'core'
    return {p.relative_to(core).as_posix() for p in core.rglob('*.py')
            if p.name != '__init__.py'}


# -- docstrings --------------------------------------------------------------------------
def docstrings(path):
    """(line, text) of every docstring of a module: its own, its classes' and functions'."""
    try:
        tree = ast.parse(path.read_text(encoding='utf-8'))
    except SyntaxError:
        return []
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            text = ast.get_docstring(node, clean=False)
            if text:
                found.append((node.body[0].lineno, text))
    return found


def missing_in_docstrings(tree):
    """Every missing name in the package's docstrings: 'file:line: name (now X?)'."""
    missing = []
    for path in tree.modules:
        bases = [path.parent] + list(path.parent.parents)[:3]
        for line, text in docstrings(path):
            for name in missing_names(tree, text, bases):
                at = line + text[:max(text.find(name), 0)].count('\n')
                missing.append('%s:%d: %s%s' % (path.relative_to(tree.repo), at, name,
                                                tree.suggestion(name)))
    return missing


def markdown_files(repo):
    repo = pathlib.Path(repo)
    return [repo / 'README.md'] + sorted((repo / 'docs').glob('*.md'))


@functools.lru_cache(maxsize=None)
def repo_tree():
    return Tree(REPO)


# -- the tests ---------------------------------------------------------------------------
def test_every_name_in_readme_and_docs_exists():
    tree = repo_tree()
    missing = []
    for path in markdown_files(REPO):
        missing += missing_in_markdown(tree, path.read_text(encoding='utf-8'),
                                       path.relative_to(REPO).as_posix())
    assert not missing, 'named in the docs but not in the tree:\n' + '\n'.join(missing)


def _fake_repo(tmp_path):
    core = tmp_path / PACKAGE_NAME / 'core'
    (core / 'monitoring').mkdir(parents=True)
    (tmp_path / 'docs').mkdir()
    (tmp_path / 'test').mkdir()
    for init in (core.parent, core, core / 'monitoring'):
        (init / '__init__.py').write_text('"""A package."""\n')
    (core / 'monitoring' / 'fault_monitor.py').write_text(
        '"""Fault monitor."""\n\n\nclass FaultMonitor:\n    def rebase(self):\n'
        '        self.window = 1\n\n\ndef monitor_step():\n    pass\n')
    (tmp_path / 'docs' / 'reliability.md').write_text('# Reliability\n')
    (tmp_path / 'test' / 'test_fault_monitor.py').write_text('')
    return core


def test_the_docs_check_can_fail(tmp_path):
    _fake_repo(tmp_path)
    tree = Tree(tmp_path)
    text = '\n'.join([
        'The monitor: `core/monitoring/fault_monitor.py` (`FaultMonitor.rebase`),',
        '`torque_calib_ros.core.monitoring.fault_monitor.monitor_step`, `reliability.md`,',
        'tested by `test/test_fault_monitor.py`; see docs/reliability.md.',
        'Stale: `core/fault_monitor.py`, `torque_calib_ros.core.fault_monitor`,',
        '`core.monitoring.fault_monitor.gone`, `FaultMonitor.reset`,',
        '`fault_monitor.monitor_stop`, `test/test_core_fault_monitor.py`, `small_linalg.py`,',
        'docs/perf.md and `scripts/bench_core.py`.',
        '| eq. 1 | `core/monitoring/fault_monitor.py` `FaultMonitor.rebase`, `monitor_go` |',
    ])
    missing = [m.split(': ', 1)[1].split(' (now ')[0]
               for m in missing_in_markdown(tree, text, 'X.md')]
    assert sorted(missing) == sorted([
        'core/fault_monitor.py', 'torque_calib_ros.core.fault_monitor',
        'core.monitoring.fault_monitor.gone', 'FaultMonitor.reset',
        'fault_monitor.monitor_stop', 'test/test_core_fault_monitor.py', 'small_linalg.py',
        'docs/perf.md', 'scripts/bench_core.py',
        'monitor_go in torque_calib_ros/core/monitoring/fault_monitor.py'])


def test_readme_layout_lists_every_core_module():
    tree = repo_tree()
    named, stray = layout_core_modules(tree, (REPO / 'README.md').read_text(encoding='utf-8'))
    unlisted = sorted(core_modules(tree) - named)
    assert not unlisted and not stray, (
        "README's layout table does not list (under core/): %s; lists what is no module "
        'there: %s' % (unlisted, stray))


def test_the_layout_check_can_fail(tmp_path):
    _fake_repo(tmp_path)
    (tmp_path / PACKAGE_NAME / 'core' / 'errors.py').write_text('')
    (tmp_path / PACKAGE_NAME / 'core' / 'monitoring' / 'isolation.py').write_text('')
    tree = Tree(tmp_path)
    readme = '\n'.join([
        '## Repository layout', '', '| path | what |', '| --- | --- |',
        '| `torque_calib_ros/core/` | the core: `errors.py` |',
        '| `core/monitoring/` | `fault_monitor.py`, `small_linalg.py` |',
        '| `scripts/` | `bench_core.py` |', '', '## Next', '| `core/x/` | `y.py` |'])
    named, stray = layout_core_modules(tree, readme)
    assert sorted(core_modules(tree) - named) == ['monitoring/isolation.py']
    assert stray == ['core/monitoring: small_linalg.py']


def test_every_path_a_docstring_names_exists():
    missing = missing_in_docstrings(repo_tree())
    assert not missing, 'named in docstrings but not in the tree:\n' + '\n'.join(missing)


def test_the_docstring_check_can_fail(tmp_path):
    core = _fake_repo(tmp_path)
    (core / 'monitoring' / 'stale.py').write_text(
        '"""\nBeside core.fault_monitor (core/fault_monitor.py), see\n'
        'torque_calib_ros.core.monitoring.fault_monitor.FaultMonitor and\n'
        'core/monitoring/fault_monitor.py.\n"""\n\n\ndef f():\n'
        '    """Call torque_calib_ros.core.monitoring.gone and core.monitoring.fault_monitor."""\n'
        '\n\ndef g():\n    """FaultMonitor.rebase, not FaultMonitor.reset."""\n')
    missing = missing_in_docstrings(Tree(tmp_path))
    assert missing[1] == ('%s/core/monitoring/stale.py:2: core.fault_monitor'
                          ' (now core.monitoring.fault_monitor?)' % PACKAGE_NAME)
    missing = [m.split(' (now ')[0] for m in missing]
    assert missing == [
        '%s/core/monitoring/stale.py:2: core/fault_monitor.py' % PACKAGE_NAME,
        '%s/core/monitoring/stale.py:2: core.fault_monitor' % PACKAGE_NAME,
        '%s/core/monitoring/stale.py:9: torque_calib_ros.core.monitoring.gone' % PACKAGE_NAME,
        '%s/core/monitoring/stale.py:13: FaultMonitor.reset' % PACKAGE_NAME]
