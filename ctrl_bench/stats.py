"""Statistics across sessions: mean +/- std and Welch's t-test against the baseline row; bootstrap
intervals, interquartile mean and probability of improvement; Kaplan-Meier medians and the
log-rank test for times that may never come (E_t, k_s); the power of Welch's test."""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import stats as _st
from scipy.optimize import brentq


def present(values) -> np.ndarray:
    """The values that exist (None and NaN dropped), as floats."""
    arr = np.array([np.nan if v is None else v for v in values], dtype=float)
    return arr[~np.isnan(arr)]


def mean_std(values) -> tuple[float | None, float | None, int]:
    """Mean and sample std (ddof = 1, None for one value) of the values present, and their count."""
    v = present(values)
    if v.size == 0:
        return None, None, 0
    std = float(np.std(v, ddof=1)) if v.size > 1 else None
    return float(np.mean(v)), std, int(v.size)


def welch_p(a, b) -> float | None:
    """Two-sided p-value of Welch's t-test (unequal variances); None when it is undefined."""
    a, b = present(a), present(b)
    if a.size < 2 or b.size < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        return None  # too few values, or no spread in either: the statistic is undefined
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # nearly identical data
        p = _st.ttest_ind(a, b, equal_var=False).pvalue
    return None if p is None or math.isnan(p) else float(p)


# --- interval estimates (the practice of Agarwal et al. 2021, "Deep RL at the edge of the
# statistical precipice"), computed with scipy.stats.bootstrap -------------------------------

CONFIDENCE = 0.95
RESAMPLES = 5000
SEED = 0  # every interval draws its resamples from this seed: tables are byte-stable
POWER = 0.8


def _bootstrap(statistic, samples, batch: int | None = None) -> tuple[float, float] | None:
    """The percentile bootstrap interval of ``statistic`` over ``samples``, each resampled on
    its own (stratified: a row's sessions are resampled within the row); None when a sample has
    fewer than two values."""
    if any(s.size < 2 for s in samples):
        return None
    if all(np.ptp(s) == 0 for s in samples):  # no spread: every resample gives the same value
        v = float(statistic(*(s[None, :] for s in samples), axis=-1)[0])
        return v, v
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy's degenerate-distribution warning at tiny S
        res = _st.bootstrap(
            samples,
            statistic,
            n_resamples=RESAMPLES,
            batch=batch,
            vectorized=True,
            paired=False,
            confidence_level=CONFIDENCE,
            method="percentile",
            rng=np.random.default_rng(SEED),
        )
    lo, hi = res.confidence_interval
    return float(lo), float(hi)


def _mean_diff(x, y, axis=-1):
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


def diff_ci(a, b) -> tuple[float, float] | None:
    """95% bootstrap interval of mean(a) - mean(b), a and b resampled independently."""
    return _bootstrap(_mean_diff, (present(a), present(b)))


def welch_ci(a, b) -> tuple[float, float] | None:
    """95% interval of mean(a) - mean(b) from Welch's t (close to nominal for normal samples at
    any S: the Welch-Satterthwaite approximation to the Behrens-Fisher problem)."""
    a, b = present(a), present(b)
    if a.size < 2 or b.size < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # nearly identical data
        ci = _st.ttest_ind(a, b, equal_var=False).confidence_interval(CONFIDENCE)
    return float(ci.low), float(ci.high)


def _iqm(x, axis=-1):
    return _st.trim_mean(x, 0.25, axis=axis)


def iqm(values) -> float | None:
    """Interquartile mean: the mean of the middle half (25% trimmed from each end, as rliable's
    ``aggregate_iqm``); None below 4 values, where it trims nothing or everything."""
    v = present(values)
    return float(_iqm(v)) if v.size >= 4 else None


def iqm_ci(values) -> tuple[float, float] | None:
    v = present(values)
    return _bootstrap(_iqm, (v,)) if v.size >= 4 else None


def _p_greater(x, y, axis=-1):
    """P(X > Y) + P(X = Y) / 2 over all pairs (the Mann-Whitney U over n m)."""
    x = np.moveaxis(np.asarray(x), axis, -1)[..., :, None]
    y = np.moveaxis(np.asarray(y), axis, -1)[..., None, :]
    return (x > y).mean(axis=(-2, -1)) + 0.5 * (x == y).mean(axis=(-2, -1))


def p_better(a, b, lower_is_better: bool = False) -> float | None:
    """Probability of improvement: that a random value of ``a`` beats a random value of ``b``
    (is larger, or smaller where ``lower_is_better``), ties counting one half."""
    a, b = present(a), present(b)
    if a.size == 0 or b.size == 0:
        return None
    return float(_p_greater(b, a) if lower_is_better else _p_greater(a, b))


def p_better_ci(a, b, lower_is_better: bool = False) -> tuple[float, float] | None:
    a, b = present(a), present(b)
    pair = (b, a) if lower_is_better else (a, b)
    batch = max(1, 2_000_000 // max(1, a.size * b.size))  # bounds the pairwise array
    return _bootstrap(_p_greater, pair, batch=batch)


# --- censored times: Kaplan-Meier and the log-rank test (scipy.stats.ecdf, logrank) ------------


def censored(values, censor_at) -> _st.CensoredData:
    """Times to an event, the sessions without one (None / NaN) censored at ``censor_at``: they
    took longer than the budget. ``censor_at``: one budget, or one per session (read where the
    session has no value); None: above every observed time (the estimates depend only on the
    order)."""
    arr = np.array([np.nan if v is None else v for v in values], dtype=float)
    missing = np.isnan(arr)
    events = arr[~missing]
    if censor_at is None:
        censor_at = float(events.max()) + 1.0 if events.size else 1.0
    right = np.broadcast_to(np.asarray(censor_at, dtype=float), arr.shape)[missing]
    return _st.CensoredData(uncensored=events, right=right)


def _events(data: _st.CensoredData) -> int:
    return len(data) - data.num_censored()


def km_median(values, censor_at) -> float | None:
    """Kaplan-Meier median time: the first time at which the estimated share of sessions still
    without the event falls to one half or below; None when it never does (the median lies
    beyond the budget)."""
    data = censored(values, censor_at)
    if _events(data) == 0:
        return None
    sf = _st.ecdf(data).sf
    hit = np.flatnonzero(sf.probabilities <= 0.5 + 1e-9)  # a running product: 0.5000000000000001
    return float(sf.quantiles[hit[0]]) if hit.size else None


def logrank_p(a, b, censor_a, censor_b) -> float | None:
    """Two-sided p-value of the log-rank test of two censored samples; None without an event."""
    x, y = censored(a, censor_a), censored(b, censor_b)
    if _events(x) + _events(y) == 0 or len(x) == 0 or len(y) == 0:
        return None
    p = _st.logrank(x, y).pvalue
    return None if math.isnan(p) else float(p)


# --- power of Welch's test ----------------------------------------------------------------------


def welch_power(delta: float, s1: float, n1: int, s2: float, n2: int, alpha: float = 0.05):
    """Power of the two-sided Welch t-test at level ``alpha`` to detect a true difference of
    means ``delta``, for samples of sizes n1, n2 from normals of stds s1, s2 (noncentral t with
    the Welch-Satterthwaite degrees of freedom)."""
    v1, v2 = s1**2 / n1, s2**2 / n2
    se = math.sqrt(v1 + v2)
    if se == 0:  # no spread: any difference is found, none is falsely found
        return 1.0 if delta != 0 else 0.0
    df = (v1 + v2) ** 2 / (v1**2 / (n1 - 1) + v2**2 / (n2 - 1))
    crit = _st.t.ppf(1 - alpha / 2, df)
    nc = abs(delta) / se
    upper, lower = _st.nct.sf(crit, df, nc), _st.nct.cdf(-crit, df, nc)
    # scipy's noncentral t can return NaN far in a tail; the opposite tail is negligible there
    return float(np.nan_to_num(upper, nan=1.0) + np.nan_to_num(lower, nan=0.0))


def _defined(s1, n1, s2, n2) -> bool:
    return (
        None not in (s1, s2)
        and n1 >= 2
        and n2 >= 2
        and not (math.isnan(s1) or math.isnan(s2))
        and s1 + s2 > 0
    )


def min_detectable(s1, n1, s2, n2, power: float = POWER, alpha: float = 0.05) -> float | None:
    """The smallest difference of means that Welch's test detects with ``power`` from samples of
    sizes n1, n2 whose stds are s1, s2; None when the stds or sizes leave it undefined."""
    if not _defined(s1, n1, s2, n2):
        return None
    se = math.sqrt(s1**2 / n1 + s2**2 / n2)
    f = lambda d: welch_power(d, s1, n1, s2, n2, alpha) - power  # noqa: E731
    hi = se
    while f(hi) < 0:
        hi *= 2
    return float(brentq(f, 0.0, hi, xtol=1e-10 * se))


def sessions_needed(
    delta, s1, s2, power: float = POWER, alpha: float = 0.05, cap: int = 100_000
) -> int | None:
    """The smallest S (sessions per row, equal in both) at which Welch's test detects a true
    difference ``delta`` between normals of stds s1, s2 with ``power``; None for no difference,
    undefined stds, or beyond ``cap``."""
    if delta is None or not _defined(s1, 2, s2, 2) or delta == 0 or math.isnan(delta):
        return None
    ok = lambda n: welch_power(delta, s1, n, s2, n, alpha) >= power  # noqa: E731
    if ok(2):
        return 2
    lo, hi = 2, 4
    while not ok(hi):
        if hi >= cap:
            return None
        lo, hi = hi, min(hi * 2, cap)
    while hi - lo > 1:  # power grows with n: bisect on (lo fails, hi passes)
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi
