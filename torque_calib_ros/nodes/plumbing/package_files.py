"""Where the package's installed data files are (share/torque_calib_ros), or the source tree's."""
import os

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError

PACKAGE = 'torque_calib_ros'
# nodes/plumbing/ -> nodes/ -> torque_calib_ros/ -> the source tree's root
SOURCE_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))))


def bundled_file(*parts):
    """Return a file installed to share/torque_calib_ros, or the source tree's copy of it."""
    try:
        path = os.path.join(get_package_share_directory(PACKAGE), *parts)
        if os.path.exists(path):
            return path
    except (PackageNotFoundError, OSError):
        pass   # not installed, or no ament prefix set up: running from the source tree
    return os.path.join(SOURCE_ROOT, *parts)
