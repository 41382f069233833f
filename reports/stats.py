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
# interquartile mean (IQM) with a stratified-bootstrap interval and the probability of improvement, both computed
# here with their `rliable` package: its estimators (metrics.aggregate_iqm, metrics.probability_of_improvement)
# give every point estimate and its get_interval_estimates the percentile intervals.
#
# Speed (BENCHMARKS.md, "Reports"): rliable's bootstrap calls its statistic once per resample (~0.03 ms a step
# here), aggregate_iqm costs ~0.2 ms a call and probability_of_improvement (scipy's mannwhitneyu) ~0.9 ms, so a
# report's ~170 cells one at a time would take minutes. Each call bootstraps many columns at once instead: the
# scores of every (row, configuration) with the same number of runs form one (runs x columns) matrix, rliable's
# StratifiedBootstrap resamples the runs of each column within that column (the strata), and the statistic is
# evaluated for all columns per resample: the IQM as aggregate_iqm computes it, P(X > Y) as
# probability_of_improvement does for one task (U / (n m), ties one half), per column (tests/test_robust_stats.py
# checks both against rliable's own functions column by column). Point estimates are rliable's functions.
BOOTSTRAP_REPS = 5000  # bootstrap resamples per interval (rliable's default is 50,000; 5000 moves the 95% ends < 1%)
BOOTSTRAP_SEED = 0  # the intervals are reproducible: the same runs give the same table


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean (rliable's aggregate_iqm: the mean after cutting floor(n / 4) of the sorted values from
    each end); n = 5 -> the mean of the middle 3. NaN for no values."""
    from rliable import metrics

    x = np.asarray(values, dtype=float)
    return math.nan if len(x) == 0 else float(metrics.aggregate_iqm(x[:, None]))


def improvement_probability(x: Sequence[float], y: Sequence[float], higher_is_better: bool = True) -> float:
    """P(X better than Y) for a run X of one configuration and a run Y of another, each drawn at random (rliable's
    probability_of_improvement for one task: the Mann-Whitney U statistic over n_x n_y, ties one half); values
    are negated for a lower-is-better row. 0.5: no difference; 1: every run of X beats every run of Y."""
    from rliable import metrics

    sign = 1.0 if higher_is_better else -1.0
    a, b = sign * np.asarray(x, dtype=float), sign * np.asarray(y, dtype=float)
    if len(a) == 0 or len(b) == 0:
        return math.nan
    return float(metrics.probability_of_improvement(a[:, None], b[:, None]))


def iqm_columns(scores: np.ndarray) -> np.ndarray:
    """The IQM of each column of ``scores`` (runs, columns), as aggregate_iqm's trim_mean at 0.25 gives it: the
    sorted column less int(n / 4) values at each end, averaged (sorted here: trim_mean's scipy wrapper costs
    ~0.2 ms a call, several times the bootstrap's own step)."""
    cut = scores.shape[0] // 4
    return np.sort(scores, axis=0)[cut:scores.shape[0] - cut].mean(axis=0)


def improvement_columns(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) of each column pair of ``x`` (n, columns) and ``y`` (m, columns): U / (n m), ties one half."""
    diff = x[:, None, :] - y[None, :, :]
    return ((diff > 0) + 0.5 * (diff == 0)).mean(axis=(0, 1))


class _SeededGlobalRng:
    """rliable's resampling draws from NumPy's global generator (np.random.choice): seed it for the call, then
    put back whatever state the caller had."""

    def __enter__(self):
        self.saved = np.random.get_state()
        np.random.seed(BOOTSTRAP_SEED)

    def __exit__(self, *exc):
        np.random.set_state(self.saved)


def _intervals(groups: dict[tuple, list[int]], scores, func, level: float, reps: int) -> dict[int, tuple]:
    """{index: (low, high)}: one rliable get_interval_estimates call per group of same-shaped columns;
    ``scores(indices)`` gives the group's matrix (or matrices), ``func`` the per-column statistic."""
    from rliable import library as rly

    out = {}
    with _SeededGlobalRng():
        for indices in groups.values():
            _, interval = rly.get_interval_estimates({"group": scores(indices)}, func, reps=reps,
                                                     confidence_interval_size=level)
            for j, i in enumerate(indices):
                out[i] = (float(interval["group"][0, j]), float(interval["group"][1, j]))
    return out


def iqm_intervals(samples: Sequence[Sequence[float]], level: float = 0.95,
                  reps: int = BOOTSTRAP_REPS) -> list[tuple[float, float, float]]:
    """(IQM, low, high) of each sample: the stratified-bootstrap percentile interval of its IQM (each sample's
    runs resampled among themselves); NaN bounds for fewer than 2 values. Deterministic for given samples."""
    xs = [np.asarray(v, dtype=float) for v in samples]
    groups: dict[tuple, list[int]] = {}
    for i, x in enumerate(xs):
        if len(x) >= 2:
            groups.setdefault((len(x),), []).append(i)
    bounds = _intervals(groups, lambda idx: np.stack([xs[i] for i in idx], axis=1), iqm_columns, level, reps)
    return [(iqm(x), *bounds.get(i, (math.nan, math.nan))) for i, x in enumerate(xs)]


def improvement_intervals(pairs: Sequence[tuple[Sequence[float], Sequence[float], bool]], level: float = 0.95,
                          reps: int = BOOTSTRAP_REPS) -> list[tuple[float, float, float]]:
    """(P(X better than Y), low, high) of each (x, y, higher_is_better): the interval from resampling X's and Y's
    runs each within itself (rliable's StratifiedIndependentBootstrap); NaN bounds unless both have 2 or more
    runs. Deterministic for given pairs."""
    signed = [((1.0 if hib else -1.0) * np.asarray(x, float), (1.0 if hib else -1.0) * np.asarray(y, float))
              for x, y, hib in pairs]
    groups: dict[tuple, list[int]] = {}
    for i, (a, b) in enumerate(signed):
        if len(a) >= 2 and len(b) >= 2:
            groups.setdefault((len(a), len(b)), []).append(i)
    bounds = _intervals(groups, lambda idx: [np.stack([signed[i][k] for i in idx], axis=1) for k in (0, 1)],
                        improvement_columns, level, reps)
    return [(improvement_probability(a, b), *bounds.get(i, (math.nan, math.nan))) for i, (a, b) in enumerate(signed)]


def iqm_ci(values: Sequence[float], level: float = 0.95, reps: int = BOOTSTRAP_REPS) -> tuple[float, float, float]:
    """(IQM, low, high) of one sample (``iqm_intervals``)."""
    return iqm_intervals([values], level, reps)[0]


def improvement_ci(x: Sequence[float], y: Sequence[float], higher_is_better: bool = True, level: float = 0.95,
                   reps: int = BOOTSTRAP_REPS) -> tuple[float, float, float]:
    """(P(X better than Y), low, high) of one pair (``improvement_intervals``)."""
    return improvement_intervals([(x, y, higher_is_better)], level, reps)[0]
