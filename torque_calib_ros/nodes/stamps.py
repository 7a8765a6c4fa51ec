"""Header stamps and node clocks as float seconds, and back."""
from builtin_interfaces.msg import Time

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
    return clock.now().nanoseconds * 1e-9
