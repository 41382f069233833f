"""Each row of the paper's Tables III and IV against ours: the paper's change vs baseline, ours, and a verdict.

Per row (a reward term, a robot-log metric) and configuration X (no_aux, with_aux):
- the paper's change vs baseline, Delta = (X - baseline) / |baseline| x 100 %, from its reported means
  (reports/paper_values.py; no intervals there);
- ours: the same Delta from our means over runs, and P(X better) = the probability that a run of X beats a run of
  the baseline in the row's better direction, with its stratified-bootstrap 95% interval (reports/stats.py, with
  rliable; the robust table's numbers: ``robust_table.improvements`` of all the table's rows);
- the verdict: "reproduced" when our interval lies wholly on the paper's side of 0.5 (X better, or worse, as the
  paper has it), "opposite" when it lies wholly on the other side, "inconclusive (n = a vs b)" when it holds 0.5.
  A row whose paper values are equal has no direction to reproduce ("paper: no change").
"""

from __future__ import annotations

import math

import numpy as np

from reports.robust_table import BASELINE, Cells, improvements

REPRODUCED, OPPOSITE = "reproduced", "opposite"


def change_pct(value: float, baseline: float) -> float:
    """(value - baseline) / |baseline| x 100; NaN for a zero or missing baseline."""
    if baseline == 0 or math.isnan(baseline) or math.isnan(value):
        return math.nan
    return (value - baseline) / abs(baseline) * 100.0


def verdict(paper_better: float, p_low: float, p_high: float, n: int, n_base: int) -> str:
    """``paper_better``: the paper's change in the row's better direction (> 0: X better than baseline)."""
    if paper_better == 0:
        return "paper: no change"
    if math.isnan(p_low) or math.isnan(p_high):
        return f"no interval (n = {n} vs {n_base})"
    if p_low > 0.5:
        ours = 1.0
    elif p_high < 0.5:
        ours = -1.0
    else:
        return f"inconclusive (n = {n} vs {n_base})"
    return REPRODUCED if ours * paper_better > 0 else OPPOSITE


def comparison_rows(cells: list[Cells], paper: dict[str, tuple[float, float, float]], paper_configs: tuple[str, ...],
                    labels: dict[str, str], adjusted: dict | None = None) -> list[dict]:
    """One dict per (row the paper reports, configuration other than the baseline): the module doc's columns;
    a cell's ``key`` names it in ``paper`` (rows the paper lacks, e.g. shaping terms, are left out). ``adjusted``:
    ``gait_adjusted.adjusted_rows`` of the same cells, each row's gait-adjusted change beside the plain one."""
    out = []
    better = improvements(cells, list(cells[0].values) if cells else [])  # the robust table's numbers
    for cell in cells:
        key = cell.key
        if key not in paper:
            continue
        base = cell.values.get(BASELINE, [])
        ours_base = sum(base) / len(base) if base else math.nan
        sign = 1.0 if cell.higher_is_better else -1.0
        for config in paper_configs:
            if config == BASELINE or config not in cell.values:
                continue
            reported = paper[key]
            paper_delta = change_pct(reported[paper_configs.index(config)], reported[paper_configs.index(BASELINE)])
            values = cell.values[config]
            ours_delta = change_pct(sum(values) / len(values) if values else math.nan, ours_base)
            p, lo, hi = better[(cell.label, config)]
            paper_better = sign * (reported[paper_configs.index(config)] - reported[paper_configs.index(BASELINE)])
            row = {"row": cell.label, "config": labels.get(config, config), "paper_delta_pct": paper_delta,
                   "ours_delta_pct": ours_delta, "p_better": p, "p_low": lo, "p_high": hi,
                   "verdict": verdict(paper_better, lo, hi, len(values), len(base))}
            if adjusted is not None:
                row["adjusted"] = adjusted["changes"].get((cell.label, config))
                row["explained"] = adjusted["explained"].get(cell.label, math.nan)
            out.append(row)
    return out


def _pct(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{x:+.1f}%"


def comparison_markdown(title: str, rows: list[dict], note: str = "") -> str:
    """The rows as a Markdown table with a title line; ``note`` ends the caption (e.g. which runs do not walk)."""
    gait = any("adjusted" in r for r in rows)
    extra = " Ours Δ adjusted for gait [95% CI] |" if gait else ""
    lines = [f"**{title}: the paper's change vs baseline against ours**", "",
             "| Row | Configuration | Paper Δ vs baseline | Ours Δ vs baseline | P(better than baseline) [95% CI] | Verdict |"
             + extra, "|---|---|---|---|---|---|" + ("---|" if gait else "")]
    for r in rows:
        p = "n/a" if math.isnan(r["p_better"]) else f"{r['p_better']:.2f}"
        if not (math.isnan(r["p_low"]) or math.isnan(r["p_high"])):
            p += f" [{r['p_low']:.2f}, {r['p_high']:.2f}]"
        adj = ""
        if gait:
            a = r.get("adjusted")
            adj = " n/a |" if a is None else f" {_pct(a[0])} [{_pct(a[1])}, {_pct(a[2])}] |"
        lines.append(f"| {r['row']} | {r['config']} | {_pct(r['paper_delta_pct'])} | {_pct(r['ours_delta_pct'])} | {p} "
                     f"| {r['verdict']} |" + adj)
    counts = {v: sum(r["verdict"] == v for r in rows) for v in (REPRODUCED, OPPOSITE)}
    lines += ["", f"{counts[REPRODUCED]} of {len(rows)} reproduced, {counts[OPPOSITE]} opposite, "
                  f"{len(rows) - counts[REPRODUCED] - counts[OPPOSITE]} neither (inconclusive or no direction). Δ = "
                  f"(X - baseline) / |baseline| in %, from means (penalties are negative: less negative is better); "
                  f"a verdict needs our P interval wholly on one side of 0.5.{_gait_note(rows) if gait else ''}{note}"]
    return "\n".join(lines) + "\n"


def _gait_note(rows: list[dict]) -> str:
    shares = sorted({r["row"]: r["explained"] for r in rows if math.isfinite(r.get("explained", math.nan))}.values())
    told = (f" the gait explains a median {100 * float(np.median(shares)):.0f}% of the spread within configurations "
            f"(partial R², over the rows; {100 * shares[0]:.0f}-{100 * shares[-1]:.0f}%)") if shares else ""
    return (" Adjusted for gait: a least-squares fit of a run's value on its configuration and its lateral and "
            f"ipsilateral contact correlations (its walk-check's gait; reports/gait_adjusted.py);{told}.")
