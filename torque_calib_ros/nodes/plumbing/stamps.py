"""Header stamps and node clocks as float seconds, and back."""
import time

from builtin_interfaces.msg import Time
from rclpy.clock import ClockType, ROSClock

NANOSECONDS = 1_000_000_000


def stamp_seconds(stamp):
    """Return a header stamp in seconds, or None when it is unset (zero)."""
    if stamp.sec == 0 and stamp.nanosec == 0:
        return None
    return stamp.sec + stamp.nanosec * 1e-9


def time_message(seconds):
    ns = int(round(seconds * NANOSECONDS))
    return Time(sec=ns // NANOSECONDS, nanosec=ns % NANOSECONDS)


def clock_seconds(clock):
    """
    Return the clock's time in seconds.

    A ROS clock without simulated time is the system clock: read directly, a tenth of the
    cost of clock.now() (which builds a Time object), called twice per sample pair.
    """
    if clock.clock_type == ClockType.SYSTEM_TIME or (
            isinstance(clock, ROSClock) and not clock.ros_time_is_active):
        return time.time()
    return clock.now().nanoseconds * 1e-9
