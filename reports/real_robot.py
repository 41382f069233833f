"""The paper's "Performance Metrics Comparison on Real Robot" table from robot logs.

Each log gives the nine metrics (robot_metrics.py). The unit of a configuration's sample is the policy, not
the log: the logs one policy drove (the same ``run_id`` in their metadata; the paper's protocol is 2 runs of one
policy) are averaged into one value, and a cell is the mean over the configuration's policies, with a 95% t
interval when it has two or more. Two logs of one seed's policy are repeated measurements of one sample, and
counting them as two would give a single-seed comparison an interval it does not have. A log without a run id
(a real robot's, converted without one) is its own policy. Columns in the paper's order (baseline, no_aux,
with_aux), then any other configuration names found, alphabetically.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass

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


@dataclass
class MeasuredLogs:
    """Robot logs read once, by configuration (the table's order), with each log's nine metrics."""

    files: dict[str, list[str]]
    logs: dict[str, list[RobotLog]]
    metrics: dict[str, list[dict[str, float]]]
    torque_safe_frac: float
    torque_rate_safe: float

    @property
    def order(self) -> list[str]:
        return list(self.logs)

    def policies(self, config: str) -> list[list[int]]:
        """The configuration's logs grouped by the policy that drove them (indices into its logs; module doc)."""
        groups: dict[str, list[int]] = {}
        for i, log in enumerate(self.logs[config]):
            groups.setdefault(log.meta.run_id or f"log {i}", []).append(i)
        return list(groups.values())

    def cells(self) -> list[Cells]:
        """Each metric's per-policy values (the mean of its logs) by configuration: the cells of both tables and
        the paper comparison."""
        groups = {c: self.policies(c) for c in self.order}
        runs = {c: [self.logs[c][g[0]].meta.run_id for g in groups[c]] for c in self.order}
        return [Cells(m.label, m.higher_is_better, DECIMALS[m.key],
                      {c: [float(np.mean([self.metrics[c][i][m.key] for i in g])) for g in groups[c]]
                       for c in self.order}, m.unit, key=m.key, runs=runs) for m in METRICS]


def read_logs(paths: list[str]) -> list[tuple[str, RobotLog]]:
    """Every log of ``paths`` (``collect_logs``), read and validated once: (file, log) pairs."""
    return [(f, read(f)) for f in collect_logs(paths)]


def logs_of(pairs: list[tuple[str, RobotLog]], policy: str | None, paths: list[str]) -> list[tuple[str, RobotLog]]:
    """The (file, log) ``pairs`` the ``policy`` (teacher | student; None: any) drove; UserInputError naming
    ``paths`` when there are none."""
    chosen = [(f, log) for f, log in pairs if policy is None or log.meta.policy == policy]
    if not chosen:
        raise UserInputError(f"no robot logs of a {policy} in {', '.join(paths)}; write them with `lab eval "
                             f"{'--run TEACHER_RUN' if policy == 'teacher' else '--policy DIR/policy.onnx'} --out ...`")
    return chosen


def measure_logs(paths: list[str], torque_safe_frac: float = DEFAULT_TORQUE_SAFE_FRAC,
                 torque_rate_safe: float = DEFAULT_TORQUE_RATE_SAFE, policy: str | None = None,
                 pairs: list[tuple[str, RobotLog]] | None = None) -> MeasuredLogs:
    """Every log of ``paths`` (``collect_logs``), or only those the ``policy`` (teacher | student) drove, and its
    metrics (module doc). ``pairs``: ``read_logs(paths)`` when the caller has read them already."""
    found: dict[str, list[tuple[str, RobotLog]]] = {}
    for f, log in logs_of(read_logs(paths) if pairs is None else pairs, policy, paths):
        found.setdefault(log.meta.configuration, []).append((f, log))
    order = [c for c in CONFIG_LABELS if c in found] + sorted(c for c in found if c not in CONFIG_LABELS)
    return MeasuredLogs({c: [f for f, _ in found[c]] for c in order}, {c: [lg for _, lg in found[c]] for c in order},
                        {c: [log_metrics(lg, torque_safe_frac=torque_safe_frac, torque_rate_safe=torque_rate_safe)
                             for _, lg in found[c]] for c in order}, torque_safe_frac, torque_rate_safe)


def real_robot_robust_table(measured: MeasuredLogs) -> Table:
    """The metric table's cells as IQM and probability of improvement over the baseline (robust_table.py)."""
    return robust_table("Performance Metrics Comparison", measured.cells(), measured.order, CONFIG_LABELS,
                        "a policy's metric (the mean of its logs)")


def real_robot_table(measured: MeasuredLogs) -> tuple[Table, dict[str, list[str]]]:
    """The table and the log files used per configuration."""
    order = measured.order
    rows = []
    for cell in measured.cells():
        stats = [mean_ci(cell.values[c]) for c in order]
        rows.append(Row(cell.label, [s[0] for s in stats], cell.higher_is_better, cell.decimals,
                        [(s[1], s[2]) for s in stats], cell.unit))
    logs = measured.logs
    steps = {c: sum(len(lg.frame) for lg in logs[c]) for c in order}
    limits = ", ".join(f"{v:g}" for v in sorted(set(np.round(TORQUE_LIMITS, 3))))
    def counted(c: str) -> str:
        n, k = len(measured.policies(c)), len(logs[c])
        return f"{CONFIG_LABELS.get(c, c)}: {n} polic{'ies' if n > 1 else 'y'}, {k} log{'s' if k > 1 else ''}, {steps[c]} steps"

    caption = (f"Performance metrics from robot logs: each policy's logs averaged, then the mean over a "
               f"configuration's policies with a 95% t interval where a column has two or more "
               f"({'; '.join(counted(c) for c in order)}). "
               f"Bold best, underlined second; arrows give the better direction. Safe occupancy: every joint "
               f"|tau| <= {measured.torque_safe_frac:g} x its torque limit ({limits} N m) and |dtau/dt| <= "
               f"{measured.torque_rate_safe:g} N m/s "
               f"(thresholds ours: the paper gives none). Energy = sum_t,j |tau dq| dt over each log, so it grows "
               f"with the log's length; the paper's energy / power ratios (1240 s, 945 s, 1023 s) match neither its "
               f"2 runs x 10,000 steps at 50 Hz (2 x 200 s) nor each other, so its magnitudes cannot be reproduced.")
    table = Table("Performance Metrics Comparison", [CONFIG_LABELS.get(c, c) for c in order], rows, caption)
    return table, measured.files
