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


# ------------------------------------------------------------------ robust statistics for few runs
# Agarwal et al., "Deep RL at the Edge of the Statistical Precipice" (NeurIPS 2021): with few runs report the
# interquartile mean (IQM) with a stratified-bootstrap interval and the probability of improvement. The
# `rliable` package implements them, but it cannot run on this project's stack: rliable 1.2.0 needs arch < 8,
# arch 7.x does not import under pandas 3.1 (its deprecate_kwarg decorator changed), and arch >= 8 rejects the
# random_state rliable passes (BENCHMARKS.md, "Reports"). The same estimators, written out:
BOOTSTRAP_REPS = 5000  # bootstrap resamples per interval (rliable's default is 50,000; 5000 moves the 95% ends < 1%)
BOOTSTRAP_SEED = 0  # the intervals are reproducible: the same runs give the same table


def _iqm_rows(x: np.ndarray) -> np.ndarray:
    """IQM of each row of x (k, n): sorted, floor(n / 4) cut from each end, the rest averaged."""
    cut = x.shape[1] // 4
    return np.sort(x, axis=1)[:, cut:x.shape[1] - cut].mean(axis=1)


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean: the mean of the values left after cutting floor(n / 4) from each end of the sorted
    values (scipy's trim_mean at 0.25, as rliable's aggregate_iqm); n = 5 -> the mean of the middle 3."""
    x = np.asarray(values, dtype=float)
    return math.nan if len(x) == 0 else float(_iqm_rows(x[None])[0])


def _better_rows(a: np.ndarray, b: np.ndarray, higher_is_better: bool) -> np.ndarray:
    """P(a run of a beats a run of b) for each row pair of a (k, n) and b (k, m), ties one half."""
    diff = a[:, :, None] - b[:, None, :]
    if not higher_is_better:
        diff = -diff
    return ((diff > 0) + 0.5 * (diff == 0)).mean(axis=(1, 2))


def _bootstrap(stat, samples: list[np.ndarray], level: float, reps: int, seed: int) -> tuple[float, float]:
    """Percentile interval of ``stat`` (rows of resamples -> one value per row) over ``reps`` resamples drawn
    with replacement within each sample (the strata: a configuration's runs are resampled among themselves)."""
    rng = np.random.default_rng(seed)
    draws = [x[rng.integers(0, len(x), size=(reps, len(x)))] for x in samples]
    lo, hi = np.quantile(stat(*draws), [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def iqm_ci(values: Sequence[float], level: float = 0.95, reps: int = BOOTSTRAP_REPS,
           seed: int = BOOTSTRAP_SEED) -> tuple[float, float, float]:
    """(IQM, low, high): the bootstrap percentile interval of the IQM; NaN bounds for fewer than 2 values."""
    x = np.asarray(values, dtype=float)
    if len(x) < 2:
        return iqm(x), math.nan, math.nan
    return (iqm(x), *_bootstrap(_iqm_rows, [x], level, reps, seed))


def improvement_probability(x: Sequence[float], y: Sequence[float], higher_is_better: bool = True) -> float:
    """P(X better than Y) for a run X of one configuration and a run Y of another, each drawn at random:
    the Mann-Whitney U statistic over n_x n_y, ties counting one half (rliable's probability_of_improvement
    for one task). 0.5: no difference; 1: every run of X beats every run of Y."""
    a, b = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(a) == 0 or len(b) == 0:
        return math.nan
    return float(_better_rows(a[None], b[None], higher_is_better)[0])


def improvement_ci(x: Sequence[float], y: Sequence[float], higher_is_better: bool = True, level: float = 0.95,
                   reps: int = BOOTSTRAP_REPS, seed: int = BOOTSTRAP_SEED) -> tuple[float, float, float]:
    """(P(X better than Y), low, high): the interval from resampling X's and Y's runs each within itself;
    NaN bounds unless both have 2 or more runs."""
    a, b = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    p = improvement_probability(a, b, higher_is_better)
    if len(a) < 2 or len(b) < 2:
        return p, math.nan, math.nan
    return (p, *_bootstrap(lambda u, v: _better_rows(u, v, higher_is_better), [a, b], level, reps, seed))
