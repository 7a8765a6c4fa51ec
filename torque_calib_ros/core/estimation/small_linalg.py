"""
Inverse and eigenvalues of one small symmetric matrix at the cost of the LAPACK call.

numpy.linalg's public functions spend 5-8 us per call on a 6 x 6 matrix in type and shape
checks and error-state set-up; the estimator's step makes two such calls per sample. The
gufuncs behind them (numpy.linalg._umath_linalg, the same LAPACK routines) take 1-4 us.
They are private to numpy, so they are used only if this numpy has them and they agree
with the public functions at import; otherwise the public functions are used. Callers
pass float64 square matrices that are not singular (the estimator checks the condition
first).
"""
import numpy as np


def _public():
    return np.linalg.inv, np.linalg.eigvalsh


def _private():
    try:
        from numpy.linalg import _umath_linalg
        inv, eigvalsh = _umath_linalg.inv, _umath_linalg.eigvalsh_lo
        probe = np.array([[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]])
        if not (np.allclose(inv(probe), np.linalg.inv(probe), rtol=1e-12, atol=0)
                and np.allclose(eigvalsh(probe), np.linalg.eigvalsh(probe), rtol=1e-12,
                                atol=0)):
            return None
        return inv, eigvalsh
    except Exception:   # any change of numpy's internals: the public path, never an error
        return None


inverse, eigenvalues = _private() or _public()
