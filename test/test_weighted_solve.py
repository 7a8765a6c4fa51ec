"""The weighted solve kernel against numpy's least squares; its loop form against one call."""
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
def test_solve_is_numpys_least_squares(unknowns, scale, max_condition):
    solve = WeightedSolve(scale, max_condition)
    a, y, sigma = systems(np.random.default_rng(8), 30, 8, unknowns)
    x, cov, cond, damped = solve.solve_many(a, y, sigma)
    assert damped[0]
    for k in range(len(a)):
        # The geometric condition: rows with their columns scaled, each made unit.
        scaled = a[k] * np.asarray(scale)
        unit = scaled[np.linalg.norm(scaled, axis=1) > 0]
        unit /= np.linalg.norm(unit, axis=1)[:, None]
        want = np.linalg.cond(unit)
        if want < 1e6:
            assert cond[k] == pytest.approx(want, rel=1e-9)
        else:   # from the normal matrix, as the damping rule needs: squared, it saturates
            assert cond[k] > 1e6
        assert damped[k] == (cond[k] > max_condition)
        aw, yw = a[k] / sigma[:, None], y[k] / sigma
        gram = aw.T @ aw
        if damped[k]:
            damped_gram = gram + np.eye(unknowns) * np.trace(gram) / unknowns / max_condition
            inv = np.linalg.inv(damped_gram)
            want_x, want_cov = np.linalg.solve(damped_gram, aw.T @ yw), inv @ gram @ inv
        else:
            want_x, want_cov = np.linalg.lstsq(aw, yw, rcond=None)[0], np.linalg.inv(gram)
        np.testing.assert_allclose(x[k], want_x, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(cov[k], want_cov, rtol=1e-9,
                                   atol=1e-9 * np.abs(want_cov).max())
        # The step's call is the loop's sample, to the bit.
        one = solve(np.ascontiguousarray(a[k]), y[k], sigma)
        for mine, loop in zip(one, (x[k], cov[k], cond[k], damped[k])):
            np.testing.assert_array_equal(mine, loop)
        weighted = solve.weighted(np.ascontiguousarray(a[k]), y[k], sigma, damped[k])
        np.testing.assert_array_equal(weighted[0], x[k])


def test_damping_is_the_mean_eigenvalue_over_max_condition():
    gram = np.diag([4.0, 1.0, 1.0])
    assert damping(np.trace(gram), 3, 2.0) == pytest.approx(1.0)
