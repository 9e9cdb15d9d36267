"""The interval estimates, censored-time statistics and power of ctrl_bench.stats, against
known cases, textbook examples and statsmodels."""

import math

import numpy as np
import pytest
from scipy import stats as st

from ctrl_bench import stats

# Freireich et al. (1963), remission times in weeks of 21 leukaemia patients on 6-MP (None:
# censored, at the times below) and 21 on placebo; the textbook example of Kaplan-Meier and the
# log-rank test (e.g. Kleinbaum & Klein, Survival Analysis): medians 23 and 8, chi^2 = 16.79.
MP_EVENTS = [6, 6, 6, 7, 10, 13, 16, 22, 23]
MP_CENSORED = [6, 9, 10, 11, 17, 19, 20, 25, 32, 32, 34, 35]
PLACEBO = [1, 1, 2, 2, 3, 4, 4, 5, 5, 8, 8, 8, 8, 11, 11, 12, 12, 15, 17, 22, 23]


def _coverage(n: int, replications: int = 200, seed: int = 7) -> tuple[float, float]:
    """Share of replications whose bootstrap and Welch 95% intervals cover the true difference
    of two normal samples of size n (means 1 and 0, stds 1 and 2)."""
    rng = np.random.default_rng(seed)
    boot = welch = 0
    for _ in range(replications):
        a, b = rng.normal(1.0, 1.0, n), rng.normal(0.0, 2.0, n)
        lo, hi = stats.diff_ci(a, b)
        boot += lo <= 1.0 <= hi
        lo, hi = stats.welch_ci(a, b)
        welch += lo <= 1.0 <= hi
    return boot / replications, welch / replications


def test_bootstrap_interval_of_a_normal_difference_covers_about_95_percent():
    boot, welch = _coverage(20)
    # 200 replications: a binomial sd of 1.5 points around the nominal 95%
    assert 0.90 <= boot <= 0.99
    assert 0.90 <= welch <= 0.99


def test_bootstrap_interval_is_too_narrow_at_three_sessions_and_welch_is_not():
    boot, welch = _coverage(3)
    assert boot < 0.88  # the percentile bootstrap cannot see the tails from 3 values
    assert welch >= 0.90


def test_intervals_are_deterministic_and_undefined_below_two_values():
    a, b = [1.0, 2.0, 4.0], [0.0, 0.5, 3.0]
    assert stats.diff_ci(a, b) == stats.diff_ci(a, b)
    assert stats.diff_ci([1.0], b) is None
    assert stats.diff_ci([1.0, None, 1.0], [0.0, 0.0]) == (1.0, 1.0)  # no spread anywhere
    ci = st.ttest_ind(a, b, equal_var=False).confidence_interval()
    assert stats.welch_ci(a, b) == pytest.approx((ci.low, ci.high))


def test_interquartile_mean_by_hand():
    assert stats.iqm([8, 1, 7, 2, 6, 3, 5, 4]) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert stats.iqm([1, 2, 3, 4, 100]) == pytest.approx(3.0)  # one trimmed at each end
    assert stats.iqm([1, 2, 300, 4]) == pytest.approx(3.0)  # the middle two
    assert stats.iqm([1, 2, 3]) is None  # below S = 4
    lo, hi = stats.iqm_ci([1, 2, 3, 4, 5, 6, 7, 8])
    assert 1 <= lo <= 4.5 <= hi <= 8


def test_probability_of_improvement_by_hand():
    # pairs (1,2) (1,3) (2,3) lose, (2,2) ties: 0.5 / 4
    assert stats.p_better([1, 2], [2, 3]) == pytest.approx(0.125)
    assert stats.p_better([1, 2], [2, 3], lower_is_better=True) == pytest.approx(0.875)
    assert stats.p_better([5, 6, 7], [1, 2]) == 1.0
    assert stats.p_better([], [1]) is None
    lo, hi = stats.p_better_ci([1, 3, 5, 7], [2, 4, 6, 8])
    assert 0 <= lo <= stats.p_better([1, 3, 5, 7], [2, 4, 6, 8]) <= hi <= 1


def _six_mp():
    """The 6-MP group as our records have it: a value per patient, None where censored, and the
    censoring times per patient."""
    values = MP_EVENTS + [None] * len(MP_CENSORED)
    return values, [0] * len(MP_EVENTS) + MP_CENSORED


def test_kaplan_meier_median_textbook():
    values, censor = _six_mp()
    assert stats.km_median(values, censor) == 23.0
    assert stats.km_median(PLACEBO, None) == 8.0
    assert st.ecdf(stats.censored(values, censor)).sf.evaluate(22) == pytest.approx(
        0.5378, abs=1e-4
    )  # the textbook's S(22)
    assert stats.km_median([3, None, None, None], 10) is None  # never down to one half
    assert stats.km_median([3, 4, None, None], 10) == 4.0
    assert stats.km_median([None, None], 10) is None
    # S(65) = 1/2 exactly, which scipy's running product gives as 0.5000000000000001
    assert stats.km_median([58, 58, 64, 65, 65, 66, 70, 104, 112, None], 400) == 65.0
    # with every censored session at the budget, it is the time the half-way session reached it
    assert stats.km_median([5, 7, 9, None, None], 100) == 9.0


def test_log_rank_textbook():
    values, censor = _six_mp()
    p = stats.logrank_p(values, PLACEBO, censor, None)
    assert p == pytest.approx(st.chi2.sf(16.79, 1), rel=2e-3)  # chi^2 = 16.79, 1 dof
    # sessions that never got there (censored at the budget) count against a row
    p = stats.logrank_p([1, 2, 3, 4, 5], [10, 11, None, None, None], 20, 20)
    assert p < 0.01
    assert stats.logrank_p([None, None], [None], 10, 10) is None  # no event at all
    assert stats.logrank_p([1, 2, 3], [1, 2, 3], 10, 10) == pytest.approx(1.0)


def test_welch_power_against_statsmodels():
    power = pytest.importorskip("statsmodels.stats.power").TTestIndPower()
    # equal stds and sizes: Welch's degrees of freedom are 2 (n - 1), the pooled test's
    for d, n in ((0.5, 10), (1.0, 3), (2.0, 5), (0.2, 100)):
        ref = power.power(effect_size=d, nobs1=n, alpha=0.05, ratio=1.0)
        assert stats.welch_power(d * 3.0, 3.0, n, 3.0, n) == pytest.approx(ref, rel=1e-6)
    for n in (3, 5, 10):
        ref = power.solve_power(effect_size=None, nobs1=n, alpha=0.05, power=0.8)
        assert stats.min_detectable(2.0, n, 2.0, n) == pytest.approx(2.0 * ref, rel=1e-5)
    for d in (0.5, 1.0, 1.5):
        n = power.solve_power(effect_size=d, nobs1=None, alpha=0.05, power=0.8)
        assert stats.sessions_needed(d, 1.0, 1.0) == math.ceil(n)


def test_power_by_hand_and_undefined_cases():
    assert stats.welch_power(0.0, 1.0, 5, 2.0, 7) == pytest.approx(0.05)  # no difference: alpha
    # unequal stds: more sessions always detect a given difference more often
    assert stats.welch_power(1.0, 1.0, 10, 3.0, 10) > stats.welch_power(1.0, 1.0, 5, 3.0, 5)
    assert stats.min_detectable(None, 3, 1.0, 3) is None
    assert stats.min_detectable(1.0, 1, 1.0, 3) is None  # one session has no spread estimate
    assert stats.min_detectable(0.0, 3, 0.0, 3) is None
    assert stats.sessions_needed(0.0, 1.0, 1.0) is None
    assert stats.sessions_needed(1e-6, 1.0, 1.0) is None  # beyond the cap
    assert stats.sessions_needed(100.0, 1.0, 1.0) == 2
    # just under the cap of 100,000 sessions: found, not given up at the last doubling
    n = stats.sessions_needed(0.0135, 1.0, 1.0)
    assert n is not None and 65_536 < n <= 100_000
    assert stats.welch_power(0.0, 1.0, n - 1, 1.0, n - 1) == pytest.approx(0.05)
    assert (
        stats.welch_power(0.0135, 1.0, n, 1.0, n)
        >= 0.8
        > stats.welch_power(0.0135, 1.0, n - 1, 1.0, n - 1)
    )
    assert stats.welch_power(1.0, 0.0, 3, 0.0, 3) == 1.0  # no spread: found for sure
