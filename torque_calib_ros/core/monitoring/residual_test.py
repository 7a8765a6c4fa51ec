"""
The residual test of the weighted solve: detection over a window, isolation by hypotheses.

With m rows and n unknowns, r^T W r follows chi-square with m - n degrees of freedom while
every sensor is healthy. Summed over a short window, each sample counting for at most what
alone would fail (so one sample the model cannot explain does not trip it), it detects.
Isolation tests hypotheses over every usable sensor, excluded ones included (fault
detection and exclusion as satellite navigation does it): the windowed sum of the solve
without each sensor (a generalized likelihood ratio per sensor, r_i^2 / (1 - P_ii)
removed), and with three redundant rows or more without each pair. Over a window in which
the arm moves the fault signatures of different sensors separate; when several hypotheses
of the fewest sensors pass, every candidate is named and none is guessed
(isolation.py decides). Each row's own chi-square(1) evidence (what leaving it out takes
off) is summed too: what re-admits an excluded sensor.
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
def residual_stats(a, y, sigma, x, cov, trusted, pairs, single, double, drop):
    """
    One sample's statistics of solution x (covariance cov) of the trusted rows: -> total.

    The hypotheses are over every row: `total` is the weighted residual sum of squares
    r^T W r of all of them, single[i] that of all but row i, and, when `pairs`, double[i, j]
    (i < j, the rest untouched) that of all but rows i and j. Each is the trusted rows'
    sum downdated, SSR - e_D^T (I - P_DD)^-1 e_D with e the standardized residuals and P
    the leverages (a_i cov a_j^T / (sigma_i sigma_j)). A hypothesis that keeps an untrusted
    row (a reading out of range, absurd: not in the solve) is inf: it is not consistent.
    drop[i] = e_i^2 / (1 - P_ii), what leaving row i out takes off the sum: its own
    chi-square(1) evidence (inf for an untrusted row).
    """
    m, n = a.shape
    e = np.zeros(m)
    w = np.zeros((m, n))      # cov a_i^T / sigma_i, so that P_ij = a_i . w_j / sigma_i
    untrusted = 0
    ssr = 0.0
    for i in range(m):
        if not trusted[i]:
            untrusted += 1
            continue
        r = y[i]
        for c in range(n):
            r -= a[i, c] * x[c]
        e[i] = r / sigma[i]
        ssr += e[i] * e[i]
        for c in range(n):
            s = 0.0
            for d in range(n):
                s += cov[c, d] * a[i, d]
            w[i, c] = s / sigma[i]
    for i in range(m):
        drop[i] = np.inf
        if trusted[i]:
            p = 0.0
            for c in range(n):
                p += a[i, c] * w[i, c]
            drop[i] = e[i] * e[i] / max(1.0 - p / sigma[i], 1e-12)
    total = ssr if untrusted == 0 else np.inf
    for i in range(m):
        left = untrusted - (0 if trusted[i] else 1)
        single[i] = np.inf if left else ssr - drop[i] if trusted[i] else ssr
    if not pairs:
        return total
    for i in range(m):
        for j in range(i + 1, m):
            left = untrusted - (0 if trusted[i] else 1) - (0 if trusted[j] else 1)
            if left:
                double[i, j] = np.inf
            elif not (trusted[i] or trusted[j]):
                double[i, j] = ssr           # the pair is all the solve left out
            elif not (trusted[i] and trusted[j]):
                # One of the pair is not in the solve: the other's downdate.
                double[i, j] = ssr - (drop[i] if trusted[i] else drop[j])
            else:
                pii, pjj, pij = 0.0, 0.0, 0.0
                for c in range(n):
                    pii += a[i, c] * w[i, c]
                    pjj += a[j, c] * w[j, c]
                    pij += a[i, c] * w[j, c]
                pii /= sigma[i]
                pjj /= sigma[j]
                pij /= sigma[i]
                det = max((1.0 - pii) * (1.0 - pjj) - pij * pij, 1e-12)
                double[i, j] = ssr - ((1.0 - pjj) * e[i] * e[i] + 2.0 * pij * e[i] * e[j]
                                      + (1.0 - pii) * e[j] * e[j]) / det
    return total


class ResidualWindow:
    """
    The last `window` samples' capped statistics of every hypothesis, and their tests.

    A hypothesis is the set of sensors it leaves out: none, one, or (with three redundant
    rows or more) two, of all m usable sensors whether the solve uses them or not. The sums
    do not depend on which sensors are excluded, so an exclusion or a re-admission does not
    restart them: a recovered sensor is judged by the same window that names a new fault.
    """

    def __init__(self, m, window, unknowns):
        self.window = window
        self.dof = m - unknowns          # of the hypothesis that keeps every sensor
        self.pairs = self.dof >= 3       # a pair left out still leaves a redundant row
        self._m = m
        # Thresholds of 1..window summed samples for every dof the window can have.
        self._thresholds = {dof: chi2_threshold(np.arange(1, window + 1) * dof)
                            for dof in range(1, m + 1)}
        self._pair_index = np.triu_indices(m, 1)
        self._no_pairs = np.zeros((1, 1))   # the kernel's argument when pairs are not tested
        self.reset()

    def reset(self):
        """Start an empty window: the test paused, or the model was re-based."""
        m, n = self._m, self.window
        self._total = np.zeros(n)
        self._single = np.zeros((n, m))
        self._double = np.zeros((n, m, m)) if self.pairs else None
        self._drop = np.zeros((n, m))
        self.count = 0   # samples added since the reset

    def threshold(self, dof, count):
        """Return the threshold of `count` summed samples of chi-square(dof)."""
        return self._thresholds[dof][count - 1]

    def stats(self, est):
        """
        Return one sample's statistics of est: (total, single, double, drop).

        r^T W r of all rows, of all but each, of all but each pair (None without pairs),
        and each row's own (what leaving it out takes off). est: the tests' WrenchEstimate
        on the trusted rows (its system weighed for them).
        """
        sys_ = est.system
        single, drop = np.empty(self._m), np.empty(self._m)
        double = np.zeros((self._m, self._m)) if self.pairs else self._no_pairs
        total = residual_stats(sys_.a, sys_.y, sys_.sigma, est.solution,
                               est.solution_covariance, est.active, self.pairs, single, double,
                               drop)
        return total, single, double if self.pairs else None, drop

    def capped(self, total, single, double, drop):
        """
        Cap one sample's statistics at their single-sample thresholds.

        Healthy noise reaches them once in 1 / FALSE_ALARM samples. The first sample after
        a step of the joint accelerations exceeds them many times over (its velocity has
        hardly changed, so the filtered acceleration and the lag allowance do not know yet):
        capped, it cannot carry the windowed sum alone, while a fault that stays fills the
        window within 2 to 4 samples (docs/reliability.md, "Acceleration steps"). An
        untrusted row's inf becomes the cap: inconsistent, as any fault that stays.
        """
        dof = self.dof
        total = min(total, self.threshold(dof, 1))
        if dof >= 2:
            np.minimum(single, self.threshold(dof - 1, 1), out=single)
        if double is not None:
            np.minimum(double, self.threshold(dof - 2, 1), out=double)
        np.minimum(drop, self.threshold(1, 1), out=drop)
        return total, single, double, drop

    def add(self, total, single, double, drop):
        """Put one sample's (capped) statistics in the window; -> samples in it."""
        k = self.count % self.window
        self._total[k], self._single[k], self._drop[k] = total, single, drop
        if double is not None:
            self._double[k] = double
        self.count += 1
        return min(self.count, self.window)

    def total(self, count):
        """Return the windowed chi-square sum of the last `count` samples."""
        return self._total[:count].sum()

    def consistent(self, count):
        """Say whether the sum of the hypothesis that keeps every sensor passes."""
        return self.total(count) <= self.threshold(self.dof, count)

    def clears(self, j, left_out, count):
        """
        Say whether sensor j's own evidence over the window clears it, beside `left_out`.

        Re-admission needs more than a consistent set that contains j: a row the others
        barely check (leverage near 1) dilutes its fault in a sum of several degrees of
        freedom. Its own chi-square(1) statistic says it: with nothing left out, what
        leaving j out takes off the sum; with one sensor left out and pairs tested, what
        leaving j out too takes off that hypothesis's sum; else (one redundant row left)
        the consistent hypothesis is itself the chi-square(1) test.
        """
        limit = self.threshold(1, count)
        if not left_out:
            return self._drop[:count, j].sum() <= limit
        if len(left_out) == 1 and self.pairs:
            i, k = sorted((left_out[0], j))
            return (self._single[:count, left_out[0]].sum()
                    - self._double[:count, i, k].sum()) <= limit
        return True

    def passing(self, size, count):
        """
        Return the hypotheses of `size` (1 or 2) left-out sensors whose window passes.

        Each is a tuple of sensor indices, the smallest windowed sum (the likeliest) first;
        none when that many left out leave no redundant row to test the rest.
        """
        dof = self.dof - size
        if dof < 1 or (size == 2 and not self.pairs):
            return []
        if size == 1:
            sums = self._single[:count].sum(axis=0)
            hypotheses = [(k,) for k in range(self._m)]
        else:
            sums = self._double[:count].sum(axis=0)[self._pair_index]
            hypotheses = list(zip(*(index.tolist() for index in self._pair_index)))
        ok = np.flatnonzero(sums <= self.threshold(dof, count))
        return [hypotheses[k] for k in ok[np.argsort(sums[ok], kind='stable')]]
