"""
The residual test of the weighted solve: detection over a window, isolation by leave-one-out.

With m rows and n unknowns, r^T W r follows chi-square with m - n degrees of freedom while
every sensor is healthy. Summed over a short window, each sample counting for at most what
alone would fail (so one sample the model cannot explain does not trip it), it detects; the
leave-one-out sums (a generalized likelihood ratio per sensor, r_i^2 / P_ii removed) say
which sensor's removal restores consistency. Over a window in which the arm moves the fault
signatures of different sensors separate; when several removals restore consistency, every
candidate is named and none is guessed. An excluded sensor's row against its prediction
from the others (r_i^2 / (1 + P_ii)) is summed the same way: the evidence for re-admission.
"""
from statistics import NormalDist

import numpy as np

from torque_calib_ros.core.compiled import kernel
from torque_calib_ros.core.estimation.sample_checks import NOMINAL

# False-alarm probability of one windowed test. Tested at every sample (500-1000 per
# second, strongly correlated windows): 1e-9 keeps a clean hour free of alarms.
FALSE_ALARM = 1e-9
# The residual test needs a model that explains the readings to their noise: the paper's
# 5-parameter model within this factor of the full compliance fit's residual.
MODEL_FIT_RATIO = 1.5


def chi2_threshold(dof, false_alarm=FALSE_ALARM):
    """
    Upper quantile of chi-square(dof), Wilson-Hilferty (no scipy on the sample path).

    Accurate to a few percent for dof >= 10 and conservative (too high) below, where the
    windowed test seldom lives.
    """
    z = NormalDist().inv_cdf(1.0 - false_alarm)
    k = np.asarray(dof, dtype=float)
    return k * (1.0 - 2.0 / (9.0 * k) + z * np.sqrt(2.0 / (9.0 * k)))**3


def residual_test_off(estimator, calibration):
    """Say why the residual of this estimator's model is not chi-square; None when it is."""
    if estimator.model == NOMINAL:
        return 'the nominal model ignores the crosstalk'
    if estimator.model != 'actual_frame':
        return None
    misfit = [s.spec.name for s in (calibration.sensors[k] for k in estimator.usable)
              if s.residual_rms_actual_frame > MODEL_FIT_RATIO * s.residual_rms]
    if misfit:
        return (f'the actual_frame model does not fit {", ".join(misfit)} to its noise '
                '(axial sensitivity): use the compliance model')
    return None


@kernel
def residual_stats(a, y, sigma, x, cov, active, leave_out, agree):
    """
    One sample's statistics of solution x (covariance cov) of rows a, y, sigma: -> total.

    Written into leave_out and agree (m,): r_i = ((y_i - a_i x) / sigma_i)^2 and the
    leverage P_ii of each row; total = sum of r over the active rows; an active row's
    leave-one-out statistic total - r_i / (1 - P_ii), an excluded row's error against its
    prediction from the others r_i / (1 + P_ii) (agree; 0 for the active). An absurd
    excluded reading gives inf: it disagrees.
    """
    m, n = a.shape
    total = 0.0
    r = np.empty(m)
    leverage = np.empty(m)
    for i in range(m):
        e = y[i]
        for c in range(n):
            e -= a[i, c] * x[c]
        e /= sigma[i]
        r[i] = e * e
        p = 0.0
        for c in range(n):
            row = 0.0
            for d in range(n):
                row += cov[c, d] * a[i, d]
            p += a[i, c] * row
        leverage[i] = p / (sigma[i] * sigma[i])
        if active[i]:
            total += r[i]
    for i in range(m):
        if active[i]:
            leave_out[i] = total - r[i] / max(1.0 - leverage[i], 1e-12)
            agree[i] = 0.0
        else:
            leave_out[i] = 0.0
            agree[i] = r[i] / (1.0 + leverage[i])
    return total


class ResidualWindow:
    """The last `window` samples' capped residual statistics of m sensors, and their tests."""

    def __init__(self, m, window):
        self.window = window
        self._m = m
        # Thresholds of 1..window summed samples for every dof the window can have.
        self._thresholds = {dof: chi2_threshold(np.arange(1, window + 1) * dof)
                            for dof in range(1, m)}
        self.no_error = np.zeros(m)   # `agree` of a sample with every sensor in the solve
        self.reset()

    def reset(self):
        """Start an empty window: the rows in the solve changed, or the test paused."""
        m, n = self._m, self.window
        self._total = np.zeros(n)
        self._leave_out = np.zeros((n, m))
        self._agree = np.zeros((n, m))
        self.count = 0   # samples added since the reset

    def threshold(self, dof, count):
        """Return the threshold of `count` summed samples of chi-square(dof)."""
        return self._thresholds[dof][count - 1]

    def stats(self, est, all_rows):
        """
        -> (chi-square statistic, leave-one-out statistics, excluded rows' errors) of est.

        est: the tests' WrenchEstimate (its system weighed for them); all_rows: the
        estimator's mask of every row, by identity the common case of no exclusion.
        """
        sys_, act = est.system, est.active
        leave_out, agree = np.empty(self._m), np.empty(self._m)
        total = residual_stats(sys_.a, sys_.y, sys_.sigma, est.solution,
                               est.solution_covariance, act, leave_out, agree)
        return total, leave_out, self.no_error if act is all_rows or act.all() else agree

    def capped(self, dof, total, leave_out, agree):
        """
        Cap one sample's statistics at their single-sample thresholds.

        Healthy noise reaches them once in 1 / FALSE_ALARM samples. The first sample after
        a step of the joint accelerations exceeds them many times over (its velocity has
        hardly changed, so the filtered acceleration and the lag allowance do not know yet):
        capped, it cannot carry the windowed sum alone, while a fault that stays fills the
        window within 2 to 4 samples (docs/reliability.md, "Acceleration steps").
        """
        if dof >= 1:
            total = min(total, self.threshold(dof, 1))
            if dof >= 2:
                np.minimum(leave_out, self.threshold(dof - 1, 1), out=leave_out)
        if agree is not self.no_error:
            agree = np.minimum(agree, self.threshold(1, 1))
        return total, leave_out, agree

    def add(self, total, leave_out, agree):
        """Put one sample's (capped) statistics in the window; -> samples in it."""
        n = self.window
        k = self.count % n
        self._total[k], self._leave_out[k], self._agree[k] = total, leave_out, agree
        self.count += 1
        return min(self.count, n)

    def total(self, count):
        """Return the windowed chi-square sum of the last `count` samples."""
        return self._total[:count].sum()

    def inconsistent(self, dof, count):
        """Say whether the window's sum fails chi-square(dof) of `count` samples."""
        return dof >= 1 and self._total[:count].sum() > self.threshold(dof, count)

    def agreeing(self, count):
        """Return whether each excluded sensor agrees with the others over the window."""
        return self._agree[:count].sum(axis=0) <= self.threshold(1, count)

    def candidates(self, active, dof, count):
        """Return the active sensors whose removal makes the window consistent (dof >= 2)."""
        limit = self.threshold(dof - 1, count)
        sums = self._leave_out[:count].sum(axis=0)
        return [k for k in np.flatnonzero(active) if sums[k] <= limit]
