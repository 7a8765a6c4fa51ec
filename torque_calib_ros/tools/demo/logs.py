"""What the demo reads in the nodes' logs: their progress, and the fault monitor's warnings."""
import re

FAULT_WARNING = re.compile(r'\[WARN\].*(disagree|jumped by|stuck at|outside the range|'
                           r'withheld by the fault monitor)')


class LogFollower:
    """New lines of a node's log that match a pattern."""

    def __init__(self, process, pattern):
        self.process, self.pattern, self.seen = process, re.compile(pattern), 0

    def new_lines(self):
        lines = [line for line in self.process.log().splitlines() if self.pattern.search(line)]
        fresh, self.seen = lines[self.seen:], len(lines)
        return fresh


def fault_warnings(log_path):
    """Count the fault monitor's warnings in a node's log (throttled to one a second)."""
    with open(log_path, encoding='utf-8', errors='replace') as f:
        return sum(1 for line in f if FAULT_WARNING.search(line))
