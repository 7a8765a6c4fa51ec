"""
How the per-sample kernels are compiled (numba), and where their machine code is cached.

Each kernel lives with the equation it computes (core/model/load_kernel.py, ...); this
module only decides the compilation. Compiling every kernel takes seconds; numba caches the
machine code beside the source (__pycache__) so later processes load it in a fraction of
that. An install directory may be read-only (a system install, a container): numba then
uses the user's cache directory. When neither can be written the cache goes to a
directory of the temporary one, and when none at all can, the kernels are compiled in
memory on every start: slower to start, never an error.
"""
import os
import pathlib
import tempfile

import numba

_PACKAGE = pathlib.Path(__file__).resolve().parents[1]


def writable(path):
    """Whether a cache directory `path` exists or can be made, and can be written."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.NamedTemporaryFile(dir=path, prefix='.probe').close()
        return True
    except OSError:
        return False


def cache_location(can_write=writable):
    """
    Choose the directory the kernels' cache goes to; None: compile in memory.

    In order: the user's NUMBA_CACHE_DIR, the package's own __pycache__ directories (numba's
    default), the user's cache directory, one in the temporary directory. Any but the
    second is handed to numba as its cache directory, so that the one named is the one used.
    """
    if numba.config.CACHE_DIR:
        return pathlib.Path(numba.config.CACHE_DIR)
    if can_write(_PACKAGE / 'core' / '__pycache__'):
        return _PACKAGE / '**' / '__pycache__'
    user = pathlib.Path(os.environ.get('XDG_CACHE_HOME') or pathlib.Path.home() / '.cache')
    for path in (user / 'numba', pathlib.Path(tempfile.gettempdir()) /
                 f'torque_calib_ros-numba-{os.getuid()}'):
        if can_write(path):
            numba.config.CACHE_DIR = str(path)
            return path
    return None


CACHE_LOCATION = cache_location()


def kernel(function):
    """Compile `function` in nopython mode, cached at CACHE_LOCATION when there is one."""
    # fastmath stays off: the kernels must give the reference's numbers to 1e-10.
    return numba.njit(cache=CACHE_LOCATION is not None, nogil=True)(function)


def cache_text():
    """Say where the compiled kernels are cached: a line of a node's start-up log."""
    if CACHE_LOCATION is None:
        return 'compiled kernels: no writable cache directory, compiled at every start'
    return f'compiled kernels cached in {CACHE_LOCATION}'
