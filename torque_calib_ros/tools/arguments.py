"""Command-line argument types shared by the subcommands."""
import argparse
import math


def finite_triple(text, what, form):
    """Parse 'x,y,z' into three finite floats, or say what is wrong in one line."""
    try:
        values = [float(v) for v in text.split(',')]
    except ValueError:
        raise argparse.ArgumentTypeError(f'{what} must be {form}, got {text!r}')
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f'{what} must be 3 finite numbers, got {text!r}')
    return tuple(values)
