"""Which bytes a file holds: its SHA-256, the way the package names an input it read."""
import hashlib
import os


def file_sha256(path):
    """SHA-256 of a file, or of a directory's files in name order (a bag)."""
    digest = hashlib.sha256()
    files = ([path] if not os.path.isdir(path) else
             sorted(os.path.join(d, f) for d, _, names in os.walk(path) for f in names))
    for name in files:
        with open(name, 'rb') as f:
            for block in iter(lambda: f.read(1 << 20), b''):
                digest.update(block)
    return digest.hexdigest()
