"""The coefficient map's analysis: what alpha_dyn and w_dyn do to the robot, from one row per teacher.

Input: a DataFrame, one row per teacher of the map, with ``alpha_dyn``, ``w_dyn``, ``head`` (False: the baseline,
no ID head, w_dyn = 0: the reference), ``seed``, ``walks`` (its walk-check at the evaluation seeds), ``run_id`` and
one column per metric of ``METRICS``, each from the teacher's robot log of the paper's protocol.
Only walking teachers enter the effects (the question is what a dose does to a robot that still walks); every
teacher is counted in the tables and drawn in the figures (a hollow marker: does not walk).

- Change vs baseline of a point, metric m: delta = mean_point(m) / mean_baseline(m) - 1, its 95% interval
  (mean_point - mean_baseline +- t_{df} se) / mean_baseline, se^2 = s_p^2 / n_p + s_b^2 / n_b, Welch-Satterthwaite
  df; the baseline mean in the denominator is taken as known (its own spread is in se).
- Dose-response per alpha_dyn: OLS m = a + b log10|w_dyn| over its walking teachers; b with its t_{n-2} interval,
  reported as % of the baseline mean per decade of |w_dyn|.
- The verdict (one question: does any w_dyn, with walking, lower the torque rate by >= 10% against w_dyn = 0?): a
  point "lowers it >= 10%" when its change's estimate is <= -10% and its interval lies wholly below 0; the answer is
  yes when some point does.
- Pareto front: the points (walking teachers' means) that no other point beats on both tracking error and the effort
  metric.
- Importances: Optuna's fANOVA over alpha_dyn, log10|w_dyn| and seed for the torque rate of the walking teachers
  with the ID head (``importance_rows``; computed in lab/reporting/map_report.py, seeded: the same rows give the
  same numbers; at tens of runs, a ranking, not a measurement).
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy import stats as st  # noqa: E402

from reports.figures import save_figure  # noqa: E402

METRICS = {  # column -> (label, unit): the map's effort rows of Table IV and its tracking objective
    "torque_rate_rms": ("Torque rate RMS", "N·m/s"),
    "action_rate_rms": ("Action rate RMS", "rad/s"),
    "energy": ("Energy", "J"),
    "torque_mean": ("Torque mean", "N·m"),
    "tracking_error_rms": ("Tracking error RMS", "m/s"),
}
TARGET_CHANGE = -0.10  # the verdict's dose effect: at least 10% lower torque rate than the baseline
ALPHA_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
PAPER_POINTS = {(0.0, 0.0, False): "baseline", (0.0, -5e-4, True): "no_aux", (3e-4, -1e-2, True): "with_aux"}


def log_objectives(path: str) -> dict[str, float]:
    """The map's metrics (``METRICS``) of one robot log: Table IV's rows (reports/robot_metrics.py) and the planar
    tracking error (reports/command_tracking.py)."""
    from reports.command_tracking import tracking_error_rms
    from reports.robot_log import read
    from reports.robot_metrics import log_metrics

    log = read(path)
    return {**{k: v for k, v in log_metrics(log).items() if k in METRICS}, "tracking_error_rms": tracking_error_rms(log)}


def point_key(row) -> tuple[float, float, bool]:
    return float(row["alpha_dyn"]), float(row["w_dyn"]), bool(row["head"])


def point_label(key: tuple[float, float, bool]) -> str:
    paper = PAPER_POINTS.get(key)
    base = "baseline (no head, w_dyn 0)" if not key[2] else f"alpha {key[0]:g}, w {key[1]:g}"
    return f"{base} = {paper}" if paper and key[2] else base


def _point_rows(df: pd.DataFrame, key: tuple[float, float, bool]) -> pd.DataFrame:
    """The teachers of the point ``key``."""
    return df[(df["alpha_dyn"] == key[0]) & (df["w_dyn"] == key[1]) & (df["head"].astype(bool) == key[2])]


def _points(df: pd.DataFrame) -> list[tuple[float, float, bool]]:
    keys = {point_key(r) for _, r in df.iterrows()}
    return sorted(keys, key=lambda k: (k[2], k[0], -k[1]))  # baseline first, then by alpha, then dose


def change_ci(x, base, level: float = 0.95) -> tuple[float, float, float]:
    """(delta, low, high) of mean(x) / mean(base) - 1 (module doc); NaN bounds without two values a side."""
    x, base = np.asarray(x, float), np.asarray(base, float)
    if len(x) == 0 or len(base) == 0:
        return math.nan, math.nan, math.nan
    mb = float(base.mean())
    delta = float(x.mean()) / mb - 1.0
    if len(x) < 2 or len(base) < 2:
        return delta, math.nan, math.nan
    vx, vb = x.var(ddof=1) / len(x), base.var(ddof=1) / len(base)
    se = math.sqrt(vx + vb)
    if se == 0:
        return delta, delta, delta
    df = (vx + vb) ** 2 / (vx ** 2 / (len(x) - 1) + vb ** 2 / (len(base) - 1))
    half = float(st.t.ppf((1 + level) / 2, df)) * se / abs(mb)
    return delta, delta - half, delta + half


def slope_ci(log_w, y, level: float = 0.95, covariates=None) -> tuple[float, float, float, int]:
    """(b, low, high, n) of the least-squares y = a + b log_w (+ covariates . gamma, (n, k)); NaN bounds without
    a residual degree of freedom, NaN b with one dose."""
    log_w, y = np.asarray(log_w, float), np.asarray(y, float)
    n = len(y)
    if n < 2 or np.ptp(log_w) == 0:
        return math.nan, math.nan, math.nan, n
    x = np.column_stack([np.ones(n), log_w, *([] if covariates is None else np.asarray(covariates, float).T)])
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    dof = n - x.shape[1]
    if dof < 1:
        return float(beta[1]), math.nan, math.nan, n
    resid = y - x @ beta
    se = math.sqrt(float(resid @ resid) / dof * float(np.linalg.pinv(x.T @ x)[1, 1]))
    half = float(st.t.ppf((1 + level) / 2, dof)) * se
    return float(beta[1]), float(beta[1]) - half, float(beta[1]) + half, n


def _walking(df: pd.DataFrame) -> pd.DataFrame:
    return df[df["walks"].astype(bool)]


def _pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:+.1f}%"


def _interval(d, lo, hi) -> str:
    return _pct(d) if not math.isfinite(lo) else f"{_pct(d)} [{_pct(lo)}, {_pct(hi)}]"


def baseline_rows(df: pd.DataFrame) -> pd.DataFrame:
    return _walking(df[~df["head"].astype(bool)])


def points_markdown(df: pd.DataFrame) -> str:
    """One row per point: teachers, walking, each metric's walking mean and its change vs the baseline."""
    base = baseline_rows(df)
    head = "| Point | Seeds | Walk | " + " | ".join(f"{lab} [{unit}]" for lab, unit in METRICS.values()) + " |"
    lines = ["**The coefficient map: each point's walking teachers, their mean and change vs the baseline**", "",
             head, "|" + "---|" * (3 + len(METRICS))]
    for key in _points(df):
        rows = _point_rows(df, key)
        walking = _walking(rows)
        cells = []
        for m in METRICS:
            if walking.empty:
                cells.append("-")
                continue
            mean = float(walking[m].mean())
            if key[2] and not base.empty:
                cells.append(f"{mean:.3g} ({_interval(*change_ci(walking[m], base[m]))})")
            else:
                cells.append(f"{mean:.3g}")
        seeds = ",".join(str(int(s)) for s in sorted(rows["seed"]))
        lines.append(f"| {point_label(key)} | {seeds} | {len(walking)}/{len(rows)} | " + " | ".join(cells) + " |")
    lines += ["", "Mean over a point's walking teachers of each teacher's robot log (the paper's protocol, evaluation "
              "seed 0, 10,000 steps at 50 Hz); in brackets its change vs the baseline's walking teachers with a 95% "
              "Welch interval (reports/coefficient_map.py). Walk: teachers that walk at evaluation seeds 0-2 of those "
              "trained; the others are left out of the means (they are drawn hollow in the figures)."]
    return "\n".join(lines) + "\n"


GAIT = ("lateral_contact_corr", "ipsilateral_contact_corr")  # each teacher's footfall correlations (its walk-check)


def slopes(df: pd.DataFrame, metric: str = "torque_rate_rms", gait: bool = False) -> list[dict]:
    """Per alpha_dyn with the head: the dose-response slope of ``metric`` over its walking teachers (module doc);
    ``gait``: adjusted for the teachers' footfall correlations (``GAIT``: their seed's draw, reports/gait_adjusted.py)."""
    base = baseline_rows(df)
    ref = float(base[metric].mean()) if not base.empty else math.nan
    out = []
    for alpha in sorted({float(a) for a in df[df["head"].astype(bool)]["alpha_dyn"]}):
        rows = _walking(df[df["head"].astype(bool) & (df["alpha_dyn"] == alpha)])
        if gait:
            rows = rows.dropna(subset=list(GAIT))
        b, lo, hi, n = slope_ci(np.log10(np.abs(rows["w_dyn"].to_numpy(float))), rows[metric].to_numpy(float),
                                covariates=rows[list(GAIT)].to_numpy(float) if gait else None)
        doses = sorted({float(w) for w in rows["w_dyn"]})
        out.append({"alpha_dyn": alpha, "slope": b, "low": lo, "high": hi, "n": n, "doses": doses,
                    "ref": ref, "metric": metric})
    return out


def slopes_markdown(df: pd.DataFrame) -> str:
    plain = _slopes_table(df, False)
    adjusted = _slopes_table(df, True) if set(GAIT) <= set(df.columns) else []
    lines = ["**Dose-response: the change per decade of |w_dyn|, per alpha_dyn (walking teachers)**", "", *plain]
    if adjusted:
        lines += ["", "Adjusted for the gait (the same fit with each teacher's lateral and ipsilateral contact "
                      "correlations as covariates):", "", *adjusted]
    lines += ["", "Least squares of each metric on log10 |w_dyn| over an alpha_dyn's walking teachers; the slope as a "
              "share of the baseline's mean per decade of |w_dyn| with its 95% t interval (n - p degrees of freedom; "
              "none without one, or with one dose). Negative: more dynamics penalty, less of the metric."]
    return "\n".join(lines) + "\n"


def _slopes_table(df: pd.DataFrame, gait: bool) -> list[str]:
    lines = ["| alpha_dyn | Teachers | Doses (-w_dyn) | " + " | ".join(lab for lab, _ in METRICS.values()) + " |",
             "|" + "---|" * (3 + len(METRICS))]
    by_metric = {m: slopes(df, m, gait) for m in METRICS}
    for i, row in enumerate(by_metric["torque_rate_rms"]):
        cells = []
        for m in METRICS:
            s = by_metric[m][i]
            scale = 1.0 / s["ref"] if math.isfinite(s["ref"]) and s["ref"] else math.nan
            cells.append(_interval(s["slope"] * scale, s["low"] * scale, s["high"] * scale))
        doses = ", ".join(f"{abs(w):g}" for w in row["doses"]) or "-"
        lines.append(f"| {row['alpha_dyn']:g} | {row['n']} | {doses} | " + " | ".join(cells) + " |")
    return lines


def verdict(df: pd.DataFrame, metric: str = "torque_rate_rms") -> dict:
    """The map's answer (module doc): every head point's change of ``metric`` vs the baseline and which lower it
    by at least 10% with an interval below 0."""
    base = baseline_rows(df)[metric]
    rows = []
    for key in _points(df):
        if not key[2]:
            continue
        walking = _walking(_point_rows(df, key))
        d, lo, hi = change_ci(walking[metric], base)
        rows.append({"point": point_label(key), "walking": len(walking), "change": d, "low": lo, "high": hi,
                     "lowers": bool(math.isfinite(hi) and hi < 0 and d <= TARGET_CHANGE)})
    return {"metric": metric, "points": rows, "answer": any(r["lowers"] for r in rows),
            "baseline_walking": int(len(base))}


def verdict_markdown(df: pd.DataFrame) -> str:
    v = verdict(df)
    n_teachers, n_walk = len(df), int(df["walks"].astype(bool).sum())
    lowered = [r for r in v["points"] if r["lowers"]]
    best = min((r for r in v["points"] if math.isfinite(r["change"])), key=lambda r: r["change"], default=None)
    if lowered:
        answer = ("**Yes**: " + "; ".join(f"{r['point']} ({_interval(r['change'], r['low'], r['high'])}, "
                                          f"{r['walking']} walking)" for r in lowered)
                  + " lower the torque rate by >= 10% against the baseline, the interval below 0.")
    else:
        lowest = f" The lowest change is {best['point']}'s, {_interval(best['change'], best['low'], best['high'])}." \
            if best else ""
        answer = f"**No dose does at this scale**: no point lowers the torque rate by >= 10% with its interval below 0.{lowest}"
    return (f"{answer} ({len(v['points'])} points with the ID head, {n_teachers} teachers of which {n_walk} walk; "
            f"the baseline's {v['baseline_walking']} walking teachers are the reference; the rule: "
            f"reports/coefficient_map.py.)\n")


def front(df: pd.DataFrame, effort: str) -> list[tuple[float, float, bool]]:
    """The points not beaten on both tracking error and ``effort`` by another (walking teachers' means)."""
    means = {}
    for key in _points(df):
        walking = _walking(_point_rows(df, key))
        if not walking.empty:
            means[key] = (float(walking["tracking_error_rms"].mean()), float(walking[effort].mean()))
    return [k for k, (e, c) in means.items()
            if not any(e2 <= e and c2 <= c and (e2, c2) != (e, c) for k2, (e2, c2) in means.items() if k2 != k)]


def importance_rows(df: pd.DataFrame, metric: str = "torque_rate_rms") -> pd.DataFrame | None:
    """The walking teachers with the ID head as the importances' data: alpha_dyn, log10|w_dyn|, seed and
    ``metric`` (lab/reporting/map_report.py hands them to Optuna's fANOVA); None with fewer than 4."""
    rows = _walking(df[df["head"].astype(bool)])
    if len(rows) < 4:
        return None
    return pd.DataFrame({"alpha_dyn": rows["alpha_dyn"].astype(float),
                         "log10_abs_w_dyn": np.log10(np.abs(rows["w_dyn"].astype(float))),
                         "seed": rows["seed"].astype(int), "value": rows[metric].astype(float)})


def importance_markdown(imp: dict[str, float] | None, n: int, seed: int) -> str:
    if imp is None:
        return "Parameter importances: fewer than 4 walking teachers with the ID head, none computed.\n"
    cells = ", ".join(f"{k} {v:.2f}" for k, v in imp.items())
    return (f"Which coefficient matters for the torque rate (Optuna's fANOVA importances over {n} walking teachers "
            f"with the ID head, seed {seed}): {cells}. At this run count a ranking, not a measurement: "
            f"fANOVA fits a random forest to {n} points, and a seed's share is the spread the gait draw adds.\n")


def _color(alpha: float, alphas: list[float]) -> str:
    return ALPHA_COLORS[alphas.index(alpha) % len(ALPHA_COLORS)]


def dose_response_figure(df: pd.DataFrame, out_base: str) -> list[str]:
    """One panel per metric: each teacher against |w_dyn| (log axis), coloured by alpha_dyn, hollow if it does not
    walk; the baseline's walking mean and 95% band; each alpha's fitted line; the doses where a teacher falls
    shaded."""
    heads = df[df["head"].astype(bool)]
    alphas = sorted({float(a) for a in heads["alpha_dyn"]})
    base = baseline_rows(df)
    fig, grid = plt.subplots(2, 3, figsize=(12, 6.4))
    axes = grid.ravel()
    x0 = min(abs(float(w)) for w in heads["w_dyn"]) / 4 if not heads.empty else 1e-4  # where w_dyn = 0 is drawn
    everyone = df[~df["head"].astype(bool)]
    for ax, (m, (label, unit)) in zip(axes, METRICS.items()):
        if not base.empty:
            mb = float(base[m].mean())
            half = float(st.t.ppf(0.975, len(base) - 1) * base[m].std(ddof=1) / math.sqrt(len(base))) \
                if len(base) > 1 else 0.0
            ax.axhline(mb, color="tab:gray", lw=1)
            ax.axhspan(mb - half, mb + half, color="tab:gray", alpha=0.15, label="baseline (w_dyn 0): mean, 95%")
        walk = everyone["walks"].astype(bool)
        ax.scatter(np.full(int(walk.sum()), x0), everyone[m][walk], color="tab:gray", s=22)
        ax.scatter(np.full(int((~walk).sum()), x0), everyone[m][~walk], facecolors="none", edgecolors="tab:gray", s=22)
        falls = heads[~heads["walks"].astype(bool)]
        for w in sorted({abs(float(x)) for x in falls["w_dyn"]}):
            ax.axvspan(w / 1.25, w * 1.25, color="tab:red", alpha=0.08)
        for a in alphas:
            rows = heads[heads["alpha_dyn"] == a]
            c = _color(a, alphas)
            walk = rows["walks"].astype(bool)
            ax.scatter(np.abs(rows["w_dyn"][walk]), rows[m][walk], color=c, s=22, label=f"alpha {a:g}")
            ax.scatter(np.abs(rows["w_dyn"][~walk]), rows[m][~walk], facecolors="none", edgecolors=c, s=22)
            s = slopes(df, m)[alphas.index(a)]
            if math.isfinite(s["slope"]) and len(s["doses"]) > 1:
                fit = rows[walk]
                x = np.log10(np.abs(fit["w_dyn"].to_numpy(float)))
                b, a0 = np.polyfit(x, fit[m].to_numpy(float), 1)
                xs = np.linspace(x.min(), x.max(), 20)
                ax.plot(10 ** xs, a0 + b * xs, color=c, lw=1)
        ax.set_xscale("log")
        ax.set_xlabel("|w_dyn|")
        ax.set_title(f"{label} [{unit}]", fontsize=9)
    handles, labels = axes[0].get_legend_handles_labels()
    axes[-1].axis("off")
    axes[-1].legend(handles, labels, fontsize=8, loc="center")
    fig.suptitle("Dose-response: each teacher (filled: walks at eval seeds 0-2; hollow: does not), the baseline at "
                 "the left edge, a line per alpha_dyn's fit; red: a dose where a teacher does not walk", fontsize=9)
    fig.tight_layout()
    paths = save_figure(fig, out_base)
    plt.close(fig)
    return paths


def pareto_figure(df: pd.DataFrame, out_base: str) -> list[str]:
    """Tracking error against torque rate and against energy: each point's walking mean, the front joined, the
    paper's three points named."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    alphas = sorted({float(a) for a in df[df["head"].astype(bool)]["alpha_dyn"]})
    for ax, effort in zip(axes, ("torque_rate_rms", "energy")):
        on = front(df, effort)
        pts = []
        for key in _points(df):
            walking = _walking(_point_rows(df, key))
            if walking.empty:
                continue
            x, y = float(walking[effort].mean()), float(walking["tracking_error_rms"].mean())
            c = _color(key[0], alphas) if key[2] else "tab:gray"
            ax.scatter(x, y, color=c, s=40 if key in on else 18, edgecolors="k" if key in on else "none")
            if key in PAPER_POINTS:
                ax.annotate(PAPER_POINTS[key], (x, y), fontsize=7, xytext=(4, 4), textcoords="offset points")
            if key in on:
                pts.append((x, y))
        if pts:
            pts.sort()
            ax.plot(*zip(*pts), color="k", lw=0.8, ls="--")
        ax.set_xlabel(f"{METRICS[effort][0]} [{METRICS[effort][1]}]")
        ax.set_ylabel("Tracking error RMS [m/s]")
    fig.suptitle("Pareto front of the map's points (walking teachers' means; ringed: on the front)", fontsize=9)
    fig.tight_layout()
    paths = save_figure(fig, out_base)
    plt.close(fig)
    return paths
