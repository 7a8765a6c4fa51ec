"""Command line entry: ``python -m torque_calib_ros fit ...`` (see torque_calib_ros.tools.cli)."""
import os

# The offline commands' linear algebra is many small products and factorisations, which
# OpenBLAS's threads slow down (4x to 17x measured on 2 shared cores, docs/performance.md):
# one thread unless the caller chose. Set before numpy loads OpenBLAS.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from torque_calib_ros.tools.cli import main  # noqa: E402

if __name__ == '__main__':
    raise SystemExit(main())
