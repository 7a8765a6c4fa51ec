"""
How the per-sample kernels are compiled (numba), and where their machine code is cached.

Each kernel lives with the equation it computes (core/model/load_kernel.py, ...); this
module only decides the compilation. Compiling every kernel takes seconds; numba caches the
machine code so later processes load it in a fraction of that. numba checks a cached
kernel against its own file only: a caller compiled with the code of a kernel in another
module (the 1 kHz step calls load_kernel.loads_one) would keep that code after the callee
changed. So the cache is a directory named by SOURCE_KEY, a hash of the source of every
module whose code or constants a kernel can reach: a change in any of them starts a new
cache. It goes beside the source (core/__pycache__, where the caches of other sources are
removed once unused for an hour); an install directory may be read-only (a system install,
a container): it goes to the user's cache directory then. When neither can be written it
goes to a directory of the temporary one, and when none at all can, the kernels are
compiled in memory on every start: slower to start, never an error.
"""
import hashlib
import os
import pathlib
import re
import shutil
import tempfile
import time

import numba

_CORE = pathlib.Path(__file__).resolve().parent
# An import of the package's modules or numba's: `from P import a, b` (the names maybe in
# parentheses over lines) or `import P`; indented ones too, so that one in a function counts.
# The newline (not ^ in multi-line mode) lets the search skip to each line start: 3x faster.
_IMPORT = re.compile(r'\n[ \t]*(?:from[ \t]+((?:torque_calib_ros|numba)[\w.]*)[ \t]+import[ \t]+'
                     r'(\([^)]*\)|[^\n]*)|import[ \t]+((?:torque_calib_ros|numba)[\w.]*))')


def imported(source):
    """Every module name the source text `source` may import: `from P import a` gives P, P.a."""
    names = set()
    for package, items, plain in _IMPORT.findall('\n' + source):
        names.update([plain] if plain else [package] + [
            f'{package}.{item}' for item in re.findall(r'\w+', items)])
    return names


def core_sources(core=_CORE):
    """Read the source (bytes) of every module under `core`, by module name."""
    sources = {}
    for directory, subdirectories, files in os.walk(core):
        subdirectories[:] = [d for d in subdirectories if d != '__pycache__']
        package = os.path.relpath(directory, core.parent.parent).replace(os.sep, '.')
        for file in files:
            if file.endswith('.py'):
                name = package if file == '__init__.py' else f'{package}.{file[:-3]}'
                with open(os.path.join(directory, file), 'rb') as source:
                    sources[name] = source.read()
    return sources


def source_key(core=_CORE):
    """
    Hash the source of every module a kernel's machine code can depend on: (key, modules).

    They are the modules that import numba or this one (those that define kernels, and this
    one, whose options are part of the machine code) and every package module those import,
    in turn: a kernel's globals (the kernels it calls, the constants numba freezes into it)
    come from there. core/ imports nothing of the package outside itself (test_layout.py), so
    core/ is all there is to read. The hash is of the sources themselves, so a version that
    changes none of them keeps the cache, and one that changes any starts a new one.
    """
    sources = core_sources(core)
    # Only a source that names numba or this module can be a root: a substring search skips
    # the regular expression on the others (two thirds of the time).
    imports = {name: imported(source.decode('utf-8')) for name, source in sources.items()
               if b'numba' in source or b'compiled' in source}
    reached = {name for name, names in imports.items()
               if __name__ in names or any(n.startswith('numba') for n in names)}
    todo = list(reached)
    while todo:
        name = todo.pop()
        if name not in imports:
            imports[name] = imported(sources[name].decode('utf-8'))
        new = imports[name] & sources.keys() - reached
        reached |= new
        todo += new
    digest = hashlib.sha256()
    for name in sorted(reached):
        digest.update(f'{name}\0{len(sources[name])}\0'.encode())
        digest.update(sources[name])
    return digest.hexdigest()[:16], sorted(reached)


def writable(path):
    """Whether a cache directory `path` exists or can be made, and can be written."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.NamedTemporaryFile(dir=path, prefix='.probe').close()
        return True
    except OSError:
        return False


def cache_location(key, can_write=writable):
    """
    Choose the directory the kernels' cache goes to, for the sources `key`; None: in memory.

    It is a directory named by the key in the first of: the user's NUMBA_CACHE_DIR, the
    package's core/__pycache__, the user's cache directory (numba's there), one in the
    temporary directory, that can be written.
    """
    name = f'torque_calib_ros-{key}'
    if numba.config.CACHE_DIR:
        return pathlib.Path(numba.config.CACHE_DIR) / name
    user = pathlib.Path(os.environ.get('XDG_CACHE_HOME') or pathlib.Path.home() / '.cache')
    for base in (_CORE / '__pycache__', user / 'numba',
                 pathlib.Path(tempfile.gettempdir()) / f'torque_calib_ros-numba-{os.getuid()}'):
        if can_write(base / name):
            return base / name
    return None


def remove_unused_caches(location, unused_for=3600.0):
    """
    Remove the caches of other sources beside `location` (the package's) unused for a while.

    No other install shares that directory, and its sources will not be those again (but for
    a reverted edit, which compiles again). Every start probes its cache directory
    (writable()), so a directory's time is when a process last started with those sources:
    one unused for `unused_for` seconds goes; one that started just before an edit may be
    compiling into its own still. The other places' caches stay: installs of other versions
    may share them.
    """
    for cache in location.parent.glob('torque_calib_ros-*'):
        try:
            if cache != location and time.time() - cache.stat().st_mtime > unused_for:
                shutil.rmtree(cache, ignore_errors=True)
        except OSError:      # removed meanwhile by another process's start
            pass


SOURCE_KEY, KEY_MODULES = source_key()
CACHE_LOCATION = cache_location(SOURCE_KEY)
if CACHE_LOCATION is not None and CACHE_LOCATION.parent == _CORE / '__pycache__':
    remove_unused_caches(CACHE_LOCATION)


def kernel(function):
    """Compile `function` in nopython mode, cached at CACHE_LOCATION when there is one."""
    # fastmath stays off: the kernels must give the reference's numbers to 1e-10.
    if CACHE_LOCATION is None:
        return numba.njit(nogil=True)(function)
    # numba takes a function's cache directory from its config when the function is
    # decorated: set for the kernels only, the process's other numba code keeps its own.
    before = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(CACHE_LOCATION)
    try:
        return numba.njit(cache=True, nogil=True)(function)
    finally:
        numba.config.CACHE_DIR = before


def cache_text():
    """Say where the compiled kernels are cached: a line of a node's start-up log."""
    if CACHE_LOCATION is None:
        return 'compiled kernels: no writable cache directory, compiled at every start'
    return (f'compiled kernels cached in {CACHE_LOCATION} (key {SOURCE_KEY}: the sources of '
            f'the {len(KEY_MODULES)} core modules they reach)')
