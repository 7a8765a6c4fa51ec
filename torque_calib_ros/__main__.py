"""Command line entry: ``python -m torque_calib_ros fit ...`` (see torque_calib_ros.tools.cli)."""

from torque_calib_ros.tools.cli import main

if __name__ == '__main__':
    raise SystemExit(main())
