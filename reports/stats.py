"""Statistics for tables: mean with a 95% interval over seeds/logs, Welch's test, ranking with ties.

Interval: Student t, mean +- t_{(1+level)/2, n-1} * s / sqrt(n) (s: sample std, ddof 1): with the
paper's 5 seeds the t interval is exact for normal data where a bootstrap of 5 points is not reliable.
n = 1 gives no interval (NaN bounds).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats as st


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high) of the Student-t interval; NaN bounds for fewer than 2 values."""
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if len(x) < 2:
        return m, math.nan, math.nan
    half = float(st.t.ppf((1 + level) / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return m, m - half, m + half


def welch_p(a: Sequence[float], b: Sequence[float]) -> float:
    """Two-sided p-value of Welch's t-test (unequal variances); NaN with fewer than 2 values a side."""
    if len(a) < 2 or len(b) < 2:
        return math.nan
    return float(st.ttest_ind(np.asarray(a, float), np.asarray(b, float), equal_var=False).pvalue)


def rank_marks(values: Sequence[float], higher_is_better: bool, decimals: int) -> list[str]:
    """'best', 'second' or '' per value, after rounding to the shown decimals; equal values share a mark.

    Best = the best distinct rounded value, second = the next distinct one (so a tie for best is two
    'best' and the next value is 'second'), NaN values get no mark.
    """
    rounded = [None if (v is None or math.isnan(v)) else round(v, decimals) for v in values]
    distinct = sorted({r for r in rounded if r is not None}, reverse=higher_is_better)
    marks = []
    for r in rounded:
        if r is None:
            marks.append("")
        elif r == distinct[0]:
            marks.append("best")
        elif len(distinct) > 1 and r == distinct[1]:
            marks.append("second")
        else:
            marks.append("")
    return marks
