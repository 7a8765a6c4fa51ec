"""The estimator's 6 x 6 inverse and eigenvalues against numpy's public functions."""
import numpy as np

from torque_calib_ros.core.estimation import small_linalg


def spd(rng, n=6, condition=1e3):
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return (q * np.geomspace(1.0, condition, n)) @ q.T


def test_the_inverse_and_eigenvalues_match_numpy():
    rng = np.random.default_rng(0)
    for _ in range(50):
        g = spd(rng)
        inv = small_linalg.inverse(g)
        assert np.allclose(inv @ g, np.eye(6), atol=1e-9)
        assert np.allclose(inv, np.linalg.inv(g), rtol=1e-10, atol=1e-14)
        assert np.allclose(small_linalg.eigenvalues(g), np.linalg.eigvalsh(g), rtol=1e-10)
        assert np.all(np.diff(small_linalg.eigenvalues(g)) >= 0)   # ascending, as eigvalsh


def test_the_public_fallback_gives_the_same():
    rng = np.random.default_rng(1)
    g = spd(rng, condition=1e6)
    inv, eig = small_linalg._public()
    assert np.allclose(inv(g), small_linalg.inverse(g), rtol=1e-9)
    assert np.allclose(eig(g), small_linalg.eigenvalues(g), rtol=1e-9)
