"""Command-line argument types, loaders and stage lines shared by the subcommands."""
import argparse
import contextlib
import math
import os
import sys
import time

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.model.joint_motion import check_bandwidth
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.tools import EXIT_INPUT


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line, like every other bad input, with its exit code."""

    def error(self, message):
        self.exit(EXIT_INPUT, f'error: {message} (see --help)\n')


def finite_triple(text, what, form):
    """Parse 'x,y,z' into three finite floats, or say what is wrong in one line."""
    try:
        values = [float(v) for v in text.split(',')]
    except ValueError:
        raise argparse.ArgumentTypeError(f'{what} must be {form}, got {text!r}')
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f'{what} must be 3 finite numbers, got {text!r}')
    return tuple(values)


def gravity_vector(text):
    return finite_triple(text, 'gravity', 'gx,gy,gz in m/s^2')


def _parsed(text, kind, what):
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not {what}: {text!r}') from None


def number(text):
    """Parse a float, or say in one line that it is not a number."""
    return _parsed(text, float, 'a number')


def positive(text):
    value = number(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f'must be a positive number, got {text}')
    return value


def not_negative(text):
    value = number(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f'must be zero or more, got {text}')
    return value


def bandwidth(text):
    """Parse a joint-motion filter bandwidth [Hz], checked as the filters check it."""
    try:
        return check_bandwidth(number(text))
    except InputError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def output_problem(path):
    """
    Say why `path` cannot be written (atomically, beside it), or None when it can.

    The one check of every file a command writes, made before it works: a command that
    computed for half a minute must not then find it has nowhere to put the result. The
    file itself may be new; its folder must exist and take new files (write_atomic makes a
    temporary file there and renames it over the target).
    """
    if not path:
        return 'an empty path'
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        return f'{path} is a directory, not a file'
    if not os.path.exists(folder):
        return f'cannot write {path}: folder {folder} does not exist'
    if not os.path.isdir(folder):
        return f'cannot write {path}: {folder} is not a folder'
    if not os.access(folder, os.W_OK | os.X_OK):
        return f'cannot write {path}: folder {folder} is not writable'
    return None


def output_file(text):
    """Check a file to write as argparse parses it, before any work: the path, or why not."""
    problem = output_problem(text)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return text


def output_folder(text):
    """Check a folder to write into (made, with its parents, when new) as argparse parses it."""
    if not text:
        raise argparse.ArgumentTypeError('an empty path')
    if os.path.exists(text) and not os.path.isdir(text):
        raise argparse.ArgumentTypeError(f'{text} is a file, not a folder')
    made_in = os.path.abspath(text)
    while not os.path.exists(made_in):
        made_in = os.path.dirname(made_in)
    if not os.path.isdir(made_in):
        raise argparse.ArgumentTypeError(f'cannot make {text}: {made_in} is not a folder')
    if not os.access(made_in, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f'cannot write in {text}: folder {made_in} is not '
                                         'writable')
    return text


@contextlib.contextmanager
def writing(option, path):
    """Turn an OSError while writing `path` (a full disk, say) into one line naming `option`."""
    try:
        yield
    except OSError as e:
        raise InputError(f'{option}: cannot write {path}: {e.strerror or e}') from None


def _integer(text):
    return _parsed(text, int, 'an integer')


def random_seed(text):
    """Parse a random seed: numpy takes integers from 0 up."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f'a seed must be 0 or more, got {text}')
    return value


def positive_count(text):
    """Parse a number of things to make (poses, ticks, harmonics): 1 or more."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be 1 or more, got {text}')
    return value


def count_or_zero(text):
    """Parse an optional number of things, where 0 means none."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be 0 or more, got {text}')
    return value


def robot_and_layout(urdf, sensors, gravity):
    """Read the sensor layout, then the URDF with the joints the layout locks fixed."""
    layout = load_layout(sensors)
    return Robot.from_file(urdf, gravity=gravity, locked_joints=dict(layout.locked_joints)), layout


BAR = 24   # characters of a progress bar


def terminal_stages(command, stream=None):
    """
    Return a callable that says on a terminal how far a long command is, else None.

    stage(text) writes a line as a stage begins; stage(text, done, total) redraws one line
    with a bar as a counted stage advances (done of total: folds, fits, starts, blocks),
    ended when done reaches total or the next stage begins. Lines go to stderr with the time
    since the start, only when it is a terminal: a script's or a pipe's output stays what
    it was.
    """
    stream = stream or sys.stderr
    if not stream.isatty():
        return None
    start = time.monotonic()
    open_bar = [False]

    def stage(text, done=None, total=None):
        head = f'{command}: {time.monotonic() - start:5.1f} s  {text}'
        if total is None:
            stream.write(('\n' if open_bar[0] else '') + head + '\n')
            open_bar[0] = False
        else:
            filled = round(BAR * done / total) if total else BAR
            finished = done >= total
            stream.write(f'\r{head} [{"#" * filled}{"." * (BAR - filled)}] {done}/{total}'
                         + ('\n' if finished else ''))
            open_bar[0] = not finished
        stream.flush()
    return stage
