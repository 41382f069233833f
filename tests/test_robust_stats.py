"""IQM, its bootstrap interval and the probability of improvement (reports/stats.py, computed with rliable),
against values derived by hand, the per-column statistics against rliable's own functions, and the _iqm tables
built from them."""

from __future__ import annotations

import math

import pytest

from reports.robust_table import Cells, robust_table
import numpy as np

from reports.stats import (improvement_ci, improvement_columns, improvement_intervals, improvement_probability, iqm,
                           iqm_ci, iqm_columns, iqm_intervals)
from reports.tables import to_markdown


def test_iqm_cuts_a_quarter_from_each_end_rounded_down():
    assert iqm([1, 2, 3, 4, 5]) == 3.0  # floor(5/4) = 1 cut each end: mean(2, 3, 4)
    assert iqm([5, 1, 100, 3, 2]) == pytest.approx((2 + 3 + 5) / 3)  # order does not matter; the outlier is cut
    assert iqm([1, 2, 3, 4]) == 2.5  # mean(2, 3)
    assert iqm([1, 2, 3]) == 2.0  # floor(3/4) = 0: the plain mean
    assert iqm(list(range(8))) == pytest.approx((2 + 3 + 4 + 5) / 4)
    assert math.isnan(iqm([]))


def test_probability_of_improvement_counts_pairs_ties_one_half():
    # pairs of (2, 3) against (1, 2): 2>1, 2=2 (one half), 3>1, 3>2 -> 3.5 / 4
    assert improvement_probability([2, 3], [1, 2]) == 0.875
    assert improvement_probability([2, 3], [1, 2], higher_is_better=False) == 0.125  # a penalty read the other way
    assert improvement_probability([1, 2, 3], [1, 2, 3]) == 0.5
    assert improvement_probability([10, 11], [1, 2, 3]) == 1.0


def test_bootstrap_intervals_hold_the_estimate_and_are_reproducible():
    est, lo, hi = iqm_ci([1, 2, 3, 4, 5])
    assert est == 3.0 and 1.0 < lo < 3.0 < hi < 5.0  # inside the range a resample's IQM can take
    assert iqm_ci([1, 2, 3, 4, 5]) == (est, lo, hi)  # seeded: the same runs give the same table
    assert iqm_ci([2, 2, 2]) == (2.0, 2.0, 2.0)  # nothing varies, nothing to resample
    assert improvement_ci([10, 11, 12], [1, 2, 3]) == (1.0, 1.0, 1.0)  # every resample separates them completely
    p, lo, hi = improvement_ci([1, 2, 3, 4, 5], [0, 1, 2, 3, 4])
    assert p == pytest.approx(0.68) and lo < 0.5 < p < hi  # 17/25: overlapping samples, an interval across 0.5
    assert math.isnan(iqm_ci([1.0])[1]) and math.isnan(improvement_ci([1.0], [0.0, 2.0])[2])


def test_column_statistics_equal_rliables_own_functions():
    """The bootstrap evaluates all columns of a resample at once; each column must give what rliable's
    aggregate_iqm and probability_of_improvement give for it alone (ties included: values on a 0.5 grid)."""
    from rliable import metrics

    rng = np.random.default_rng(3)
    x, y = rng.integers(0, 6, size=(5, 40)) / 2.0, rng.integers(0, 6, size=(4, 40)) / 2.0
    assert np.allclose(iqm_columns(x), [metrics.aggregate_iqm(x[:, [j]]) for j in range(40)], rtol=0, atol=1e-12)
    assert np.allclose(improvement_columns(x, y), [metrics.probability_of_improvement(x[:, [j]], y[:, [j]])
                                                   for j in range(40)], rtol=0, atol=1e-12)
    x[:, 0] = y[0, 0]  # every value equal: rliable's special case, 0.5
    assert improvement_columns(x, y[:1])[0] == 0.5


def test_batched_intervals_equal_one_at_a_time_in_distribution_not_in_draws():
    """Columns of different sizes go to separate bootstrap calls; a batch is deterministic, and a column's interval
    stays within the range its resampled IQM can take whatever else shares the batch."""
    samples = [[1, 2, 3, 4, 5], [10, 20], [7.0], [5, 4, 3, 2, 1]]
    got = iqm_intervals(samples)
    assert got == iqm_intervals(samples)  # seeded
    assert got[0][0] == got[3][0] == 3.0 and 1.0 < got[0][1] < 3.0 < got[0][2] < 5.0
    assert got[1][0] == 15.0 and got[1][1:] == (10.0, 20.0)  # n = 2: IQM = mean; resamples 10, 15, 20
    assert got[2][0] == 7.0 and math.isnan(got[2][1])
    state = np.random.get_state()[1].copy()
    improvement_intervals([([1, 2], [0, 3], True), ([1, 2], [0, 3], False)])
    assert (np.random.get_state()[1] == state).all()  # the caller's global NumPy generator is left as it was
    (p, lo, hi), (q, qlo, qhi) = improvement_intervals([([1, 2], [0, 3], True), ([1, 2], [0, 3], False)])
    assert p == q == 0.5 and lo < 0.5 < hi and qlo < 0.5 < qhi  # 1>0, 2>0 against 3: 2 of 4 either way


def test_robust_table_columns_and_direction():
    cells = [Cells("Torque", False, 2, {"baseline": [3.0, 3.1, 3.2], "with_aux": [2.0, 2.1, 2.2]}, "N m"),
             Cells("Tracking", True, 2, {"baseline": [0.8, 0.9, 1.0], "with_aux": [0.5, 0.6, 0.7]})]
    t = robust_table("Metrics", cells, ["baseline", "with_aux"], {"baseline": "Baseline", "with_aux": "Aux"}, "a value")
    assert t.columns == ["Baseline IQM", "Aux IQM", "P(Aux better)"]
    torque, tracking = t.rows
    assert torque.values == [pytest.approx(3.1), pytest.approx(2.1), 1.0]  # lower torque is better: Aux always wins
    assert tracking.values[2] == 0.0  # higher tracking is better: Aux never wins
    md = to_markdown(t)
    assert "| Torque [N m] ↓ | 3.10 [3.00, 3.20] | 2.10 [2.00, 2.20] | 1.00 [1.00, 1.00] |" in md
    assert "**" not in md.split("\n\n")[1]  # no bold: columns of different kinds are not ranked against each other
    assert "Baseline: 3 run(s); Aux: 3 run(s)" in t.caption


def test_paper_comparison_verdicts_both_ways():
    from reports.paper_comparison import OPPOSITE, REPRODUCED, change_pct, comparison_markdown, comparison_rows

    assert change_pct(-1.27, -1.45) == pytest.approx(12.4138, abs=1e-3)  # the paper's action rate, no_aux vs base
    assert change_pct(16.58, 16.90) == pytest.approx(-1.8935, abs=1e-3)
    paper = {"action_rate": (-1.45, -1.27, -1.23), "tracking_lin_vel": (16.90, 16.62, 16.58),
             "flat": (1.0, 1.0, 1.0)}
    cells = [  # ours: with_aux's action rate always better (less negative), no_aux's mixed; tracking: with_aux better
        Cells("Action Rate", True, 2, {"baseline": [-1.5, -1.4, -1.6], "no_aux": [-1.45, -1.55, -1.35],
                                      "with_aux": [-1.0, -1.1, -1.2]}, key="action_rate"),
        Cells("Tracking Linear Vel", True, 2, {"baseline": [16.0, 16.1, 16.2], "with_aux": [17.0, 17.1, 17.2]},
              key="tracking_lin_vel"),
        Cells("Flat", True, 2, {"baseline": [1.0, 2.0], "with_aux": [3.0, 4.0]}, key="flat"),
        Cells("Shaping", True, 2, {"baseline": [1.0, 2.0], "with_aux": [3.0, 4.0]}, key="not_in_the_paper"),
    ]
    rows = comparison_rows(cells, paper, ("baseline", "no_aux", "with_aux"), {"no_aux": "w/o", "with_aux": "w/"})
    got = {(r["row"], r["config"]): r["verdict"] for r in rows}
    assert got[("Action Rate", "w/")] == REPRODUCED  # the paper: better; ours: every run better
    assert got[("Action Rate", "w/o")] == "inconclusive (n = 3 vs 3)"
    assert got[("Tracking Linear Vel", "w/")] == OPPOSITE  # the paper: worse (-1.9%); ours: every run better
    assert got[("Flat", "w/")] == "paper: no change"
    md = comparison_markdown("Table III", rows)
    assert "| Action Rate | w/ | +15.2% | +26.7% | 1.00 [1.00, 1.00] | reproduced |" in md  # (-1.1 + 1.5) / 1.5
    assert "1 of 4 reproduced, 1 opposite, 2 neither" in md


def test_the_paper_comparison_reads_the_robust_tables_intervals():
    """Both tables bootstrap the same rows together (robust_table.improvements): the P interval a verdict rests
    on is the one the IQM table prints, cell for cell."""
    from reports.paper_comparison import comparison_rows

    cells = [Cells("Torque", False, 2, {"baseline": [3.0, 3.4, 3.1, 2.9, 3.3], "with_aux": [2.9, 3.2, 3.0, 3.5, 2.8]},
                   key="torque"),
             Cells("Tracking", True, 2, {"baseline": [0.8, 0.9, 1.0, 0.7, 0.95], "with_aux": [0.85, 0.7, 0.99, 1.1, 0.6]},
                   key="tracking")]
    table = robust_table("Metrics", cells, ["baseline", "with_aux"], {}, "a value")
    rows = comparison_rows(cells, {"torque": (3.0, 2.0, 2.5), "tracking": (1.0, 0.9, 0.8)}, ("baseline", "no_aux",
                                                                                          "with_aux"), {})
    for row, got in zip(table.rows, rows):
        assert (got["p_better"], (got["p_low"], got["p_high"])) == (row.values[2], row.intervals[2])
        assert got["p_low"] < 0.5 < got["p_high"]  # overlapping runs: inconclusive both
