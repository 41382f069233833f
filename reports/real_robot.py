"""The paper's "Performance Metrics Comparison on Real Robot" table from robot logs.

Each log gives the nine metrics (robot_metrics.py); a configuration's cell is the mean over its logs,
with a 95% t interval when it has two or more. Columns in the paper's order (baseline, no_aux,
with_aux), then any other configuration names found, alphabetically.
"""

from __future__ import annotations

import glob
import os

import numpy as np

from reports.robot_log import RobotLog, read
from reports.robot_metrics import (
    DEFAULT_TORQUE_RATE_SAFE,
    DEFAULT_TORQUE_SAFE_FRAC,
    METRICS,
    TORQUE_LIMITS,
    log_metrics,
)
from reports.robust_table import Cells, robust_table
from reports.stats import mean_ci
from reports.tables import Row, Table
from trainers.errors import UserInputError

CONFIG_LABELS = {"baseline": "Baseline", "no_aux": "Dynamics w/o Aux", "with_aux": "Dynamics w/ Aux"}
DECIMALS = {"position_error_rms": 3, "torque_mean": 3, "torque_rate_rms": 1, "action_rate_rms": 1,
            "action_acc_rms": 1, "dof_vel_rms": 3, "mechanical_power": 3, "energy": 0, "safe_occupancy": 2}


def collect_logs(paths: list[str]) -> list[str]:
    """Files named directly, or the .parquet/.csv files of named folders; UserInputError if none."""
    files = []
    for p in paths:
        if os.path.isdir(p):
            files += sorted(glob.glob(os.path.join(p, "*.parquet")) + glob.glob(os.path.join(p, "*.csv")))
        elif os.path.isfile(p):
            files.append(p)
        else:
            raise UserInputError(f"--logs {p!r} is neither a file nor a folder")
    if not files:
        raise UserInputError(f"no robot logs (.parquet/.csv) in {', '.join(paths)}; write them with `lab eval`")
    return files


def real_robot_robust_table(paths: list[str], torque_safe_frac: float = DEFAULT_TORQUE_SAFE_FRAC,
                            torque_rate_safe: float = DEFAULT_TORQUE_RATE_SAFE) -> Table:
    """The metric table's cells as IQM and probability of improvement over the baseline (robust_table.py)."""
    cells, order = real_robot_cells(paths, torque_safe_frac, torque_rate_safe)
    return robust_table("Performance Metrics Comparison", cells, order, CONFIG_LABELS, "a log's metric")


def real_robot_cells(paths: list[str], torque_safe_frac: float = DEFAULT_TORQUE_SAFE_FRAC,
                     torque_rate_safe: float = DEFAULT_TORQUE_RATE_SAFE) -> tuple[list[Cells], list[str]]:
    """Each metric's per-log values by configuration (the cells of ``real_robot_table``) and the configurations
    in the table's order."""
    logs: dict[str, list[RobotLog]] = {}
    for f in collect_logs(paths):
        log = read(f)
        logs.setdefault(log.meta.configuration, []).append(log)
    order = [c for c in CONFIG_LABELS if c in logs] + sorted(c for c in logs if c not in CONFIG_LABELS)
    per = {c: [log_metrics(lg, torque_safe_frac=torque_safe_frac, torque_rate_safe=torque_rate_safe) for lg in logs[c]]
           for c in order}
    cells = [Cells(m.label, m.higher_is_better, DECIMALS[m.key], {c: [v[m.key] for v in per[c]] for c in order}, m.unit,
                   key=m.key) for m in METRICS]
    return cells, order


def real_robot_table(paths: list[str], torque_safe_frac: float = DEFAULT_TORQUE_SAFE_FRAC,
                     torque_rate_safe: float = DEFAULT_TORQUE_RATE_SAFE) -> tuple[Table, dict[str, list[str]]]:
    """The table and the log files used per configuration."""
    logs: dict[str, list[tuple[str, RobotLog]]] = {}
    for f in collect_logs(paths):
        log = read(f)
        logs.setdefault(log.meta.configuration, []).append((f, log))
    order = [c for c in CONFIG_LABELS if c in logs] + sorted(c for c in logs if c not in CONFIG_LABELS)
    per_config = {c: [log_metrics(lg, torque_safe_frac=torque_safe_frac, torque_rate_safe=torque_rate_safe)
                      for _, lg in logs[c]] for c in order}
    rows = []
    for m in METRICS:
        stats = [mean_ci([v[m.key] for v in per_config[c]]) for c in order]
        rows.append(Row(m.label, [s[0] for s in stats], m.higher_is_better, DECIMALS[m.key],
                        [(s[1], s[2]) for s in stats], m.unit))
    steps = {c: sum(len(lg.frame) for _, lg in logs[c]) for c in order}
    limits = ", ".join(f"{v:g}" for v in sorted(set(np.round(TORQUE_LIMITS, 3))))
    counts = [f"{CONFIG_LABELS.get(c, c)}: {len(logs[c])} log{'s' if len(logs[c]) > 1 else ''}, {steps[c]} steps"
              for c in order]
    caption = (f"Performance metrics from robot logs, mean over logs per configuration, with a 95% t interval where "
               f"a column has two or more ({'; '.join(counts)}). "
               f"Bold best, underlined second; arrows give the better direction. Safe occupancy: every joint "
               f"|tau| <= {torque_safe_frac:g} x its torque limit ({limits} N m) and |dtau/dt| <= {torque_rate_safe:g} N m/s "
               f"(thresholds ours: the paper gives none). Energy = sum_t,j |tau dq| dt over each log, so it grows "
               f"with the log's length; the paper's energy / power ratios (1240 s, 945 s, 1023 s) match neither its "
               f"2 runs x 10,000 steps at 50 Hz (2 x 200 s) nor each other, so its magnitudes cannot be reproduced.")
    table = Table("Performance Metrics Comparison", [CONFIG_LABELS.get(c, c) for c in order], rows, caption)
    return table, {c: [f for f, _ in logs[c]] for c in order}
