"""The paper's "Reward Improvements with Dynamics Reward" table from training-metric histories.

Input: a long table of metric points (columns run_id, config, seed, metric, step, value) as
``lab.reporting.report_data`` fetches from MLflow. A run's value for a term = the mean of its
``episode_sum/<term>`` over its last ``last_k`` logged iterations up to its selected checkpoint (default
``CONVERGED_WINDOW``; a shorter run uses what it has). A cell = mean over the seeds of a configuration with its
95% t interval; optionally Welch's p-value against the baseline.
Rows: the 16 terms in the paper's order and names, then the dynamics reward.
"""

from __future__ import annotations

import math

import pandas as pd

from reports.paper_values import CONVERGED_WINDOW
from reports.real_robot import CONFIG_LABELS
from reports.robust_table import Cells, robust_table
from reports.stats import mean_ci, welch_p
from reports.tables import Row, Table
from trainers.names import DYNAMICS_TERM, PAPER_LABELS, REWARD_TERMS, SHAPING_TERMS, episode_sum_key

DECIMALS = {"tracking_lin_vel": 2, "tracking_ang_vel": 2}



def window_markdown(last_k: int) -> str:
    """The sentence that states Table III's window (a generated block of RESULTS.md: it cannot disagree)."""
    return (f"Mean episode sums of the paper's 16 terms plus r_dyn over each teacher's last {last_k} logged "
            f"iterations up to its selected checkpoint (the run stops there; `lab report --last-k`, default "
            f"{CONVERGED_WINDOW}: reports/paper_values.py, CONVERGED_WINDOW).\n")


def run_values(hist: pd.DataFrame, last_k: int = CONVERGED_WINDOW) -> pd.DataFrame:
    """One row per (run, term): config, seed, value = mean of the last ``last_k`` points."""
    keys = {episode_sum_key(t): t for t in (*REWARD_TERMS, DYNAMICS_TERM, *SHAPING_TERMS)}
    h = hist[hist["metric"].isin(keys)]
    h = h.sort_values("step").groupby(["run_id", "metric"], sort=False).tail(last_k)
    out = h.groupby(["run_id", "config", "seed", "metric"], as_index=False)["value"].mean()
    out["term"] = out["metric"].map(keys)
    return out


def _configs(vals: pd.DataFrame) -> list[str]:
    configs = [c for c in CONFIG_LABELS if c in set(vals["config"])]
    return configs + sorted(set(vals["config"]) - set(configs))


def _cells(vals: pd.DataFrame, configs: list[str]) -> list[Cells]:
    """One row per term in the paper's order (then r_dyn, then any shaping term that was on): each configuration's
    run values."""
    cells = []
    for term in (*REWARD_TERMS, DYNAMICS_TERM, *SHAPING_TERMS):  # shaping rows last, labelled as not the paper's
        rows = {c: vals[(vals["term"] == term) & (vals["config"] == c)] for c in configs}
        per = {c: r["value"].tolist() for c, r in rows.items()}
        if term not in REWARD_TERMS and not any(per.values()):
            continue
        cells.append(Cells(PAPER_LABELS[term], True, DECIMALS.get(term, 3), per, key=term,
                           runs={c: r["run_id"].tolist() for c, r in rows.items()}))
    return cells


def reward_cells(hist: pd.DataFrame, last_k: int = CONVERGED_WINDOW) -> tuple[list[Cells], list[str]]:
    """Each row's run values per configuration (the rows of ``reward_table``) and the configurations."""
    vals = run_values(hist, last_k)
    configs = _configs(vals)
    return _cells(vals, configs), configs


def reward_robust_table(hist: pd.DataFrame, last_k: int = CONVERGED_WINDOW) -> Table:
    """The reward table's cells as IQM and probability of improvement over the baseline (robust_table.py)."""
    cells, configs = reward_cells(hist, last_k)
    return robust_table("Reward Improvements with Dynamics Reward", cells, configs, CONFIG_LABELS,
                        f"a run's mean episode sum over its last {last_k} iterations", row_header="Reward",
                        arrows=False)


def reward_table(hist: pd.DataFrame, last_k: int = CONVERGED_WINDOW, pvalues: bool = False) -> Table:
    vals = run_values(hist, last_k)
    configs = _configs(vals)
    cells = _cells(vals, configs)
    rows = []
    for cell in cells:
        stats = [mean_ci(cell.values[c]) for c in configs]
        rows.append(Row(cell.label, [s[0] for s in stats], higher_is_better=True, decimals=cell.decimals,
                        intervals=[(s[1], s[2]) for s in stats]))
    seeds = {c: sorted(set(vals[vals["config"] == c]["seed"])) for c in configs}
    notes = []
    if pvalues and "baseline" in configs:
        others = [c for c in configs if c != "baseline"]
        for cell in cells:
            ps = [welch_p(cell.values[c], cell.values["baseline"]) for c in others]
            shown = [f"{CONFIG_LABELS.get(c, c)} {p:.3g}" for c, p in zip(others, ps) if not math.isnan(p)]
            if shown:  # Welch needs two seeds a side
                notes.append(f"Welch p vs baseline, {cell.label}: " + ", ".join(shown))
    caption = (f"Reward Improvements with Dynamics Reward: a run's value is the mean over its last {last_k} "
               f"iterations of the iteration's mean episode sum (over the episodes that ended in that iteration, "
               f"each term's weighted sum of w_i dt r_i over the episode); mean over seeds, with a 95% t interval "
               f"where a column has two or more ("
               + "; ".join(f"{CONFIG_LABELS.get(c, c)}: seed{'s' if len(s) > 1 else ''} {', '.join(map(str, s))}"
                           for c, s in seeds.items())
               + "). Higher is better for every term (tracking rewards are positive, penalties less negative); "
               "bold best, underlined second. Action Smoothness 1 is exactly 0.625 x Action Rate here "
               "(q_des = q0 + 0.25 a: 0.1 x 0.25^2 / 0.01); the paper's ratio is 0.37-0.39, so its q_des-to-action "
               "relation differs."
               + ("" if not hist.attrs.get("setups") else " Columns: " + "; ".join(
                   f"{CONFIG_LABELS.get(c, c)}: {hist.attrs['setups'][c]}" for c in configs if c in hist.attrs["setups"])
                  + "."))
    return Table("Reward Improvements with Dynamics Reward", [CONFIG_LABELS.get(c, c) for c in configs], rows,
                 caption, notes, row_header="Reward", arrows=False)
