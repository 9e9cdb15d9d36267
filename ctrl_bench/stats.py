"""Statistics across sessions: mean +/- std and Welch's t-test against the baseline row."""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import stats as _st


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
