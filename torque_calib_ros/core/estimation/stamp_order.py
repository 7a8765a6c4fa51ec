"""Gauge stamps that must not reach the output: repeated, going back, or far in the future."""
from torque_calib_ros.core.errors import MessageError
from torque_calib_ros.core.model.segments import RESET_JUMP

# A stamp further ahead of the node's clock than this is a broken clock, not a sample: were
# it published, every later (correct) sample would look older than it.
MAX_LEAD = 1.0   # s


class StampOrder:
    """Refuse stamped gauge samples that repeat, go back a little, or lead the clock."""

    def __init__(self, max_lead=MAX_LEAD):
        self.max_lead = max_lead
        self.last = None

    def check(self, stamp, now):
        if stamp is None:
            return
        if stamp > now + self.max_lead:
            raise MessageError('stamp in the future', f'gauge stamp {stamp:.6f} is '
                               f"{stamp - now:.3f} s ahead of this node's clock")
        if self.last is not None and stamp == self.last:
            raise MessageError('duplicate stamp', f'gauge stamp {stamp:.6f} repeats the last '
                               'one used')
        if self.last is not None and self.last - RESET_JUMP <= stamp < self.last:
            raise MessageError('out of order', f'gauge stamp {stamp:.6f} is not newer than the '
                               f'last one used ({self.last:.6f})')

    def used(self, stamp):
        if stamp is not None:
            self.last = stamp
