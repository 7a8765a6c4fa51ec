"""
One state per joint from a /joint_states that several publishers share.

joint_state_broadcaster, a gripper driver and a joint_state_publisher may all publish on
/joint_states, each with its own joint subset and rate, and some without velocities (empty
arrays, not zeros). A message that lacks a field is no evidence that the field is zero, and
a message that lacks a joint says nothing of it: each joint keeps the value of the last
message that carried it. The joint stream's clock is the publisher that carries the most
of the robot's joints (the arm's driver): its messages make the states the filters and the
pairing see, at their stamps; a message of a smaller subset (the gripper's) only updates
the joints it carries, which the next state holds. Interleaving the states of two
publishers would make the arm's joints stand still between them and then catch up: a
false acceleration at every message of the other publisher.

The velocities of a state are its message's, NaN for each joint it does not carry, gave no
velocity for or gave a non-finite one: core/model/joint_motion.py bridges those from the
positions.
"""
import numpy as np

from torque_calib_ros.core.errors import MessageError

# Name lists whose indices are kept: one a publisher, a few publishers at most.
MAX_NAME_LISTS = 16


class JointStates:
    """The robot's joints, merged from messages of any joint subset (see the module)."""

    def __init__(self, joint_names):
        self.names = list(joint_names)
        self._where = {n: k for k, n in enumerate(self.names)}
        n = len(self.names)
        self.positions = np.full(n, np.nan)
        self._known = np.zeros(n, dtype=bool)
        self._index = {}
        self._driving = 0        # the most robot joints one message has carried
        self.absorbed = 0        # messages that only updated the joints they carry

    def _indices(self, names):
        """(robot joint indices, message indices) of the robot's joints in a name list."""
        key = tuple(names)
        found = self._index.get(key)
        if found is None:
            if len(set(key)) != len(key):
                twice = sorted({n for n in key if key.count(n) > 1})
                raise MessageError('duplicate names', f'joints named twice: {", ".join(twice)}')
            pairs = [(self._where[n], k) for k, n in enumerate(key) if n in self._where]
            found = (np.array([p[0] for p in pairs], dtype=np.intp),
                     np.array([p[1] for p in pairs], dtype=np.intp))
            if len(self._index) >= MAX_NAME_LISTS:
                self._index.clear()
            self._index[key] = found
        return found

    def update(self, names, positions, velocities=()):
        """
        One message: -> (positions (n,), velocities (n,) or None) when it makes a state.

        None when it only updated some joints (a smaller publisher's), or carried none of
        the robot's joints after some message did. velocities: the message's (an empty or
        short array: none). MessageError when no message has given some joint yet, or
        before any has carried the robot's joints.
        """
        if len(positions) != len(names):
            raise MessageError('wrong length', f'joint state has {len(names)} names and '
                               f'{len(positions)} positions')
        ours, theirs = self._indices(names)
        if not len(ours):
            if self._driving:
                # Another device's joints (a gripper the model leaves out): nothing of ours.
                self.absorbed += 1
                return None
            raise MessageError('missing names', "joint state has none of the robot's joints "
                               f'({", ".join(self.names)})')
        values = np.asarray(positions, dtype=float)[theirs]
        if not np.isfinite(values).all():
            bad = [self.names[j] for j, x in zip(ours, values) if not np.isfinite(x)]
            raise MessageError('non-finite', f'joint positions contain NaN or inf '
                               f'({", ".join(bad)})')
        self.positions[ours] = values
        self._known[ours] = True
        if len(ours) < self._driving:
            self.absorbed += 1
            return None
        self._driving = len(ours)
        if not self._known.all():
            missing = [n for n, k in zip(self.names, self._known) if not k]
            raise MessageError('missing names', f'joints missing: {", ".join(missing)} (no '
                               'message has carried them yet)')
        measured = None
        if len(velocities) == len(names):
            v = np.asarray(velocities, dtype=float)[theirs]
            if np.isfinite(v).any():
                measured = np.full(len(self.names), np.nan)
                measured[ours] = np.where(np.isfinite(v), v, np.nan)
        return self.positions.copy(), measured
