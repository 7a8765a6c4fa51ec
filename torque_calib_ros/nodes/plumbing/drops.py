"""Counting dropped messages by reason, with one throttled warning per reason."""

# One warning per kind of dropped message per this many seconds; the count goes on.
WARNING_PERIOD = 2.0


class DropCounter:
    """
    Counts dropped messages by kind; says when a kind is due for a (throttled) warning.

    rclpy throttles per call site, which would let one kind of bad message hide another;
    this throttles per kind instead.
    """

    def __init__(self, period=WARNING_PERIOD):
        self.period = period
        self.counts = {}
        self._last_warned = {}

    def drop(self, kind, now):
        """Count one drop; True when this kind has not been warned about for `period`."""
        self.counts[kind] = self.counts.get(kind, 0) + 1
        last = self._last_warned.get(kind)
        if last is not None and now - last < self.period:
            return False
        self._last_warned[kind] = now
        return True

    def total(self):
        return sum(self.counts.values())
