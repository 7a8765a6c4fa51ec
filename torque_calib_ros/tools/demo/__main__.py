"""`python -m torque_calib_ros.tools.demo` (scripts/demo): the demo's command."""
import sys

from torque_calib_ros.tools.demo.command import main

sys.exit(main())
