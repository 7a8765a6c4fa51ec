"""Running a node's main(): spin, stop on a signal or a fatal error, exit codes."""
import signal

import rclpy
from rclpy.experimental import EventsExecutor
import rclpy.logging
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from torque_calib_ros.core.errors import InputError

# Exit code for a user error at start-up (bad parameter, file, calibration), as the CLI.
EXIT_INPUT_ERROR = 2
# The spin returns to Python at least this often to notice a node asking to exit [s].
SPIN_TIMEOUT = 0.1


def run_node(make_node, name, argv):
    """
    Run a node's main(): spin until SIGINT/SIGTERM or until the node sets exit_code.

    User errors at start-up are one fatal log line and exit code 2. The C++ events executor
    has about half the per-message overhead of the SingleThreadedExecutor, which fell behind
    at 1 kHz (scripts/bench_estimator.py). It runs callbacks inside C++, where a
    KeyboardInterrupt would be caught and logged as a failed callback, so the signals only
    set a flag that ends the spin loop (checked at least every SPIN_TIMEOUT). Between those
    checks the executor runs in C++ on a future nobody completes: a spin_once per message
    would return to this loop a thousand times a second.
    """
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    node = None
    try:
        node = make_node()
        executor = EventsExecutor()
        executor.add_node(node)
        never = Future()
        while not stop and node.exit_code is None:
            executor.spin_until_future_complete(never, timeout_sec=SPIN_TIMEOUT)
        return node.exit_code or 0
    except InputError as e:
        rclpy.logging.get_logger(name).fatal(str(e))
        return EXIT_INPUT_ERROR
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
