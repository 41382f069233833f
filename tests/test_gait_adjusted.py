"""The gait-adjusted change (reports/gait_adjusted.py): a difference the gait draw explains goes away, a true
configuration effect stays, both exactly where the data are noise-free."""

from __future__ import annotations


import numpy as np
import pytest

from reports.gait_adjusted import adjusted_changes, adjusted_rows
from reports.robust_table import Cells


def _cell(values, runs):
    return Cells("Torque Rate RMS", False, 1, values, key="torque_rate_rms", runs=runs)


def test_a_difference_the_gait_explains_is_no_effect_once_adjusted():
    """y = 100 + 50 lateral + 10 ipsilateral for everyone; with_aux's seeds drew trots (lateral -0.6 and lower), the
    baseline's half-in-phase gaits: plainly with_aux is lower, adjusted it is the same."""
    rng = np.random.default_rng(0)
    gait = {f"b{i}": (float(rng.uniform(0.0, 0.3)), float(rng.uniform(-0.2, 0.2))) for i in range(5)}
    gait |= {f"w{i}": (float(rng.uniform(-0.7, -0.4)), float(rng.uniform(-0.2, 0.2))) for i in range(5)}
    y = {r: 100 + 50 * g[0] + 10 * g[1] for r, g in gait.items()}
    cell = _cell({"baseline": [y[f"b{i}"] for i in range(5)], "with_aux": [y[f"w{i}"] for i in range(5)]},
                 {"baseline": [f"b{i}" for i in range(5)], "with_aux": [f"w{i}" for i in range(5)]})
    plain = np.mean(cell.values["with_aux"]) / np.mean(cell.values["baseline"]) * 100 - 100
    assert plain < -20  # the draw alone makes it look like a 20%+ reduction
    d, lo, hi = adjusted_changes(cell, gait)["with_aux"]
    assert d == pytest.approx(0.0, abs=1e-9) and lo == pytest.approx(0.0, abs=1e-6) and hi == pytest.approx(0.0, abs=1e-6)
    assert adjusted_changes(cell, gait)["explained"] == pytest.approx(1.0)


def test_a_true_effect_is_recovered_and_its_interval_widens_with_noise():
    rng = np.random.default_rng(1)
    gait = {f"{c}{i}": (float(rng.uniform(-0.7, 0.3)), float(rng.uniform(-0.2, 0.2))) for c in "bnw" for i in range(5)}
    base_mean = None

    def y(run, effect, noise):
        return 100 + {"b": 0.0, "n": 0.0, "w": effect}[run[0]] + 50 * gait[run][0] + noise * rng.standard_normal()

    for noise in (0.0, 2.0):
        vals = {c: [y(f"{k}{i}", -10.0, noise) for i in range(5)] for c, k in (("baseline", "b"), ("no_aux", "n"),
                                                                               ("with_aux", "w"))}
        runs = {c: [f"{k}{i}" for i in range(5)] for c, k in (("baseline", "b"), ("no_aux", "n"), ("with_aux", "w"))}
        fit = adjusted_changes(_cell(vals, runs), gait)
        base_mean = np.mean(vals["baseline"])
        d, lo, hi = fit["with_aux"]
        if noise == 0:
            assert d == pytest.approx(-10.0 / abs(base_mean) * 100) and hi - lo == pytest.approx(0.0, abs=1e-6)
            assert fit["no_aux"][0] == pytest.approx(0.0, abs=1e-9)
        else:
            assert lo < d < hi and hi - lo > 1.0 and lo < -10.0 / abs(base_mean) * 100 < hi


def test_runs_without_gait_are_left_out_and_too_few_give_no_fit():
    cell = _cell({"baseline": [1.0, 2.0], "with_aux": [1.5, 2.5]}, {"baseline": ["a", "b"], "with_aux": ["c", "d"]})
    assert adjusted_changes(cell, {"a": (0.1, 0.0), "b": (0.2, 0.1), "c": (0.0, 0.0)}) == {}  # 3 runs, 4 params
    assert adjusted_rows([cell], {}) == {"changes": {}, "explained": {}}
