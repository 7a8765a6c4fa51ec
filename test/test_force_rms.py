"""
One force RMS in the package: estimation_many.force_rms, per axis (issue 27).

The force RMS (per axis) is sqrt(mean over the samples and the 3 axes of the squared force
error), |F_err| RMS / sqrt(3). Every root mean square written in torque_calib_ros/ and
scripts/ is found in the source however it is spelt (a square root of a mean of squares, a
mean by hand over a count, a norm over the root of a count, ** 0.5): each is either that one
home or the RMS of something other than a force error, listed below with what it measures.
A new one fails the check until it says which: a force error calls force_rms.
"""
import ast
from collections import Counter
import math
import pathlib

import numpy as np

from torque_calib_ros.core.estimation.estimation_many import force_rms

ROOT = pathlib.Path(__file__).resolve().parents[1]
HOME = ('torque_calib_ros/core/estimation/estimation_many.py', 'force_rms')
# Root mean squares of other things than a force error: (file, function) -> (how many, what).
NOT_FORCE = {
    ('torque_calib_ros/core/calibration/bilinear.py', 'weighted_sensor_fit'):
        (1, "the regressor columns' scales"),
    ('torque_calib_ros/core/calibration/fit.py', 'actual_frame_of'): (1, 'a gauge residual'),
    ('torque_calib_ros/core/calibration/goodness_of_fit.py', '_relaxed_gravity'):
        (1, "a gauge's residual sigma"),
    ('torque_calib_ros/core/calibration/identifiability.py', '_rms'): (1, 'the loads (N m)'),
    ('torque_calib_ros/core/calibration/identifiability.py', 'rank_deficiency_reason'):
        (1, "the loads' column sizes"),
    ('torque_calib_ros/core/calibration/outliers.py', '_robust_fits'):
        (1, "the regressor rows' scales"),
    ('torque_calib_ros/core/calibration/report.py', '_rms'): (1, 'the gauge residuals (N m)'),
    ('torque_calib_ros/core/estimation/weighted_solve.py', 'column_scale'):
        (1, "the arm's characteristic length (m)"),
    ('torque_calib_ros/core/identification/model_terms.py', 'fit'):
        (1, 'the gauge residuals (N m)'),
    ('torque_calib_ros/core/identification/model_terms.py', 'torque_rms'):
        (1, "each sensor's torque residual (N m)"),
    ('torque_calib_ros/core/sensor_model/actual_frame.py', 'fit_actual_frame'):
        (1, 'a gauge residual'),
    ('torque_calib_ros/core/sensor_model/compliance.py', 'fit_compliance'):
        (2, "the regressor columns' scales, a gauge residual"),
}
SQUARES = {'square', 'norm', 'dot', 'vdot', 'einsum', 'inner'}
MEANS = {'mean', 'average', 'nanmean', 'len', 'size', 'shape', 'count_nonzero'}


def _name(node):
    """Return the last name of a call's function or an attribute ('sqrt' of np.sqrt)."""
    if isinstance(node, ast.Call):
        node = node.func
    if isinstance(node, ast.Attribute):
        return node.attr
    return node.id if isinstance(node, ast.Name) else None


def _power(node, exponent):
    return (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow)
            and isinstance(node.right, ast.Constant) and node.right.value == exponent)


def _is_square(node):
    if isinstance(node, ast.Call) and _name(node) in SQUARES:
        return True
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.MatMult)):
        return ast.dump(node.left) == ast.dump(node.right)
    return _power(node, 2)


def _is_mean(node):
    return (isinstance(node, (ast.Call, ast.Attribute)) and _name(node) in MEANS)


def _has(node, test):
    return any(test(n) for n in ast.walk(node))


def _is_rms(node):
    """Say whether `node` is a root mean square (of anything) as written by hand."""
    if isinstance(node, ast.Call) and _name(node) == 'sqrt' and node.args:
        inside = node.args[0]
    elif _power(node, 0.5):
        inside = node.left
    elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
        # |e| / sqrt(n): a norm over the root of a count.
        return (_has(node.left, lambda n: isinstance(n, ast.Call) and _name(n) == 'norm')
                and _has(node.right, lambda n: isinstance(n, ast.Call) and _name(n) == 'sqrt'))
    else:
        return False
    return _has(inside, _is_square) and _has(inside, _is_mean)


def rms_sites(path, base=ROOT):
    """Return a Counter of (file, function) -> the root mean squares written there."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    found = Counter()

    def visit(node, function):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            function = node.name
        if _is_rms(node):
            found[(path.relative_to(base).as_posix(), function)] += 1
            return      # one RMS, however many roots and means it is written with
        for child in ast.iter_child_nodes(node):
            visit(child, function)
    visit(tree, '<module>')
    return found


def python_sources():
    paths = sorted((ROOT / 'torque_calib_ros').rglob('*.py'))
    for path in sorted((ROOT / 'scripts').iterdir()):
        if path.is_file() and (path.suffix == '.py' or path.read_text(
                encoding='utf-8', errors='replace').startswith('#!/usr/bin/env python')):
            paths.append(path)
    return paths


def force_rms_homes(paths, base=ROOT):
    """Return the root mean squares of `paths` beyond the known ones of something else."""
    found = Counter()
    for path in paths:
        found.update(rms_sites(path, base))
    return dict(found - Counter({site: n for site, (n, _) in NOT_FORCE.items()}))


def test_the_force_rms_has_one_home():
    homes = force_rms_homes(python_sources())
    assert homes == {HOME: 1}, (
        'a root mean square that is not estimation_many.force_rms: a force error calls '
        'force_rms; anything else goes in NOT_FORCE with what it measures')


def test_the_home_check_can_fail(tmp_path):
    stray = tmp_path / 'harness' / 'stray.py'
    stray.parent.mkdir()
    twins = ('np.sqrt(np.mean(np.sum(np.square(e), axis=1)))',   # the norm, as harness/ had
             'np.sqrt(np.mean(e ** 2))', 'math.sqrt(sum(x * x for x in e) / len(e))',
             'np.linalg.norm(e) / np.sqrt(len(e))', 'np.mean(np.square(e)) ** 0.5',
             'float(np.sqrt((e ** 2).mean()))', 'np.sqrt(np.einsum("ij,ij", e, e) / e.size)')
    stray.write_text('"""x."""\n' + ''.join(f'\n\ndef twin_{k}(e):\n    return {text}\n'
                                            for k, text in enumerate(twins)))
    homes = force_rms_homes([stray], tmp_path)
    assert homes == {('harness/stray.py', f'twin_{k}'): 1 for k in range(len(twins))}
    # Not a root mean square: a direction's norm, a root, a mean.
    stray.write_text('def f(e, cov):\n    return (e / np.linalg.norm(e), math.sqrt(cov[0, 0]), '
                     'np.mean(e))\n')
    assert force_rms_homes([stray], tmp_path) == {}


def test_force_rms_is_per_axis():
    # (3, 4, 0) N: |F_err| = 5 N, per axis sqrt(25 / 3).
    assert force_rms([[3.0, 4.0, 0.0]]) == math.sqrt(25.0 / 3.0)
    assert force_rms(np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])) == math.sqrt(25.0 / 6.0)
    assert force_rms([[1.0, -2.0, 2.0], [0.0, 0.0, -6.0]]) == math.sqrt((9.0 + 36.0) / 6.0)
    errors = np.random.default_rng(0).normal(size=(50, 3))
    norm = math.sqrt(np.mean(np.sum(np.square(errors), axis=1)))
    assert math.isclose(force_rms(errors), norm / math.sqrt(3.0), rel_tol=1e-12)
    assert math.isnan(force_rms(np.zeros((0, 3)))) and math.isnan(force_rms([]))
