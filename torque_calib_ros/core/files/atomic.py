"""Atomic file replacement: a reader sees the old file or the new one, never half of one."""
import os
import tempfile


def write_atomic(path, text):
    """
    Write `text` to `path` in place of what was there.

    `text`: a str, bytes (a PNG report, say), or str pieces one after another (a table of
    100 000 rows, so that its whole text is never held, nor its encoding).
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix='.' + os.path.basename(path) + '.', dir=folder)
    try:
        # mkstemp makes the file private; give it the permissions open() would have.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        binary = isinstance(text, bytes)   # a PNG report, say
        with os.fdopen(fd, 'wb' if binary else 'w', encoding=None if binary else 'utf-8') as f:
            if isinstance(text, (str, bytes)):
                f.write(text)
            else:
                f.writelines(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    dir_fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)
