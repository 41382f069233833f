"""A table's cells as statistics for few runs: the interquartile mean of each configuration's runs with its
stratified-bootstrap 95% interval, and the probability that a run of each configuration beats a run of the
baseline, with its interval (reports/stats.py, with rliable; Agarwal et al., NeurIPS 2021).

Input: per row (a reward term, a robot-log metric) the values of every run per configuration, as the mean
tables use them. Columns: "<configuration> IQM" for each configuration, then "P(<configuration> better)"
against the baseline for the others. P reads in the row's better direction: for a penalty, less negative
is better; for a robot metric, its arrow.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from reports.stats import BOOTSTRAP_REPS, improvement_intervals, iqm_intervals
from reports.tables import Row, Table

BASELINE = "baseline"
P_DECIMALS = 2


@dataclass
class Cells:
    """One row's runs: ``values[config]`` = one value per run."""

    label: str
    higher_is_better: bool
    decimals: int
    values: dict[str, list[float]]
    unit: str = ""
    key: str = ""  # the term or metric name (trainers.names, reports.robot_metrics), e.g. for the paper's values
    runs: dict[str, list[str]] = field(default_factory=dict)  # runs[config][i]: the run of values[config][i]


def others_of(configs: list[str]) -> list[str]:
    """The configurations compared with the baseline (none without one)."""
    return [c for c in configs if c != BASELINE] if BASELINE in configs else []


def improvements(rows: list[Cells], configs: list[str]) -> dict[tuple[str, str], tuple[float, float, float]]:
    """{(row label, configuration): (P(configuration better than baseline), low, high)} for every row and every
    configuration of ``others_of(configs)``, bootstrapped together (reports/stats.py): the robust table and the
    paper comparison read the same numbers from the same rows."""
    keys = [(r.label, c) for r in rows for c in others_of(configs)]
    stats = improvement_intervals([(r.values.get(c, []), r.values.get(BASELINE, []), r.higher_is_better)
                                   for r in rows for c in others_of(configs)])
    return dict(zip(keys, stats))


def robust_table(title: str, rows: list[Cells], configs: list[str], labels: dict[str, str], what: str,
                 row_header: str = "Metric", arrows: bool = True) -> Table:
    """IQM and P(better than baseline) columns for ``configs`` (module doc); ``what`` names a run's value for
    the caption."""
    others = others_of(configs)
    columns = [f"{labels.get(c, c)} IQM" for c in configs] + [f"P({labels.get(c, c)} better)" for c in others]
    iqms = iter(iqm_intervals([r.values.get(c, []) for r in rows for c in configs]))
    better = improvements(rows, configs)
    out = []
    for r in rows:
        stats = [next(iqms) for _ in configs] + [better[(r.label, c)] for c in others]
        out.append(Row(r.label, [s[0] for s in stats], r.higher_is_better, r.decimals, [(s[1], s[2]) for s in stats],
                       r.unit, [r.decimals] * len(configs) + [P_DECIMALS] * len(others)))
    counts = "; ".join(f"{labels.get(c, c)}: {len(rows[0].values.get(c, [])) if rows else 0} run(s)" for c in configs)
    caption = (f"{title} as statistics for few runs ({counts}): per configuration the interquartile mean (IQM: the "
               f"runs' mean after cutting a quarter of them, rounded down, from each end) of {what}, with a 95% "
               f"stratified-bootstrap percentile interval ({BOOTSTRAP_REPS} resamples of each configuration's runs); "
               f"P(X better) = the probability that a run of X beats a run of the baseline in the row's better "
               f"direction (Mann-Whitney U / n m, ties one half; 0.5 = no difference), with its bootstrap interval. "
               f"No interval with fewer than 2 runs. Computed with rliable (Agarwal et al., \"Deep RL at the Edge of "
               f"the Statistical Precipice\", NeurIPS 2021).")
    return Table(f"{title} (IQM, probability of improvement)", columns, out, caption, row_header=row_header,
                 arrows=arrows, ranked=False)
