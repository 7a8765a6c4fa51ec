"""WeightedSolve's fast form (a stack of systems) against its per-sample reference."""
import numpy as np
import pytest

from torque_calib_ros.core.estimation.weighted_solve import damping, WeightedSolve


def systems(rng, count, rows, unknowns):
    a = rng.normal(size=(count, rows, unknowns))
    a[0, :, 0] = a[0, :, 1] * (1 + 1e-7)   # nearly singular: damped
    a[1, 2] = 0.0                          # a sensor that sees nothing at this pose
    return a, rng.normal(size=(count, rows)), rng.uniform(0.5, 2.0, rows)


@pytest.mark.parametrize('unknowns, scale', [(6, [2.0] * 3 + [1.0] * 3), (3, [1.0] * 3)])
@pytest.mark.parametrize('max_condition', [5.0, 1e3])
def test_fast_form_is_the_reference(unknowns, scale, max_condition):
    solve = WeightedSolve(scale, max_condition)
    a, y, sigma = systems(np.random.default_rng(8), 30, 8, unknowns)
    x, cov, cond, damped = solve.solve_many(a, y, sigma)
    bare = solve.solve_many(a, y, sigma, covariance=False)
    assert damped[0] and bare[1] is None
    for k in range(len(a)):
        x1, cov1, cond1, damped1 = solve(a[k], y[k], sigma[:])
        assert cond[k] == pytest.approx(cond1, rel=1e-9) and damped[k] == damped1
        np.testing.assert_allclose(x[k], x1, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(bare[0][k], x1, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(cov[k], cov1, rtol=1e-9, atol=1e-9 * np.abs(cov1).max())


def test_damping_is_the_mean_eigenvalue_over_max_condition():
    gram = np.diag([4.0, 1.0, 1.0])
    assert damping(np.trace(gram), 3, 2.0) == pytest.approx(1.0)
