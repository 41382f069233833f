"""`lab report --study NAME` of a coefficient map (a study file of ``kind = "map"``): its teachers read from the
committed results folders alone (the map's own and those it ``reuses``; the CLI opens them and names the design),
analysed by reports/coefficient_map.py.

A teacher counts when it is a FINISHED teacher of the study's profile whose (alpha_dyn, w_dyn, head) is one of the
map's points and whose seed is one of that point's; its robot log is its folder's ``logs/*_teacher_e0.parquet``
(evaluation seed 0). A point or seed without one is named in the summary as missing, never filled in.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass

import pandas as pd

from lab.reporting.report import write_text
from lab.reporting.report_data import gait_covariates
from lab.store.run_record import PROFILE_TAG, SEED_TAG, WALKS
from reports import coefficient_map as cm
from trainers.errors import UserInputError

IMPORTANCE_SEED = 0  # fANOVA's forest: the same rows give the same importances
BLOCKS = ("map_summary", "map_verdict", "map_points", "map_slopes", "map_importance")  # docs/coefficient_map.md


@dataclass(frozen=True)
class MapDesign:
    """What the report needs of a map's study file: its name, profile, every (alpha_dyn, w_dyn, head, seed) it
    trains, and the name of its own results folder (the others are the folders it reuses)."""
    name: str
    profile: str
    trials: tuple[tuple[float, float, bool, int], ...]
    own_folder: str


def _teacher_row(run, folder: str, gait: tuple[float, ...]) -> dict:
    """A counted teacher's row: its point, seed, verdict, minutes, the map's metrics of its seed-0 robot log and its
    gait covariates (``report_data.gait_covariates``; NaN where it logged none)."""
    tags, params = run.record["tags"], run.record["params"]
    log = sorted(glob.glob(os.path.join(run.folder, "logs", "*_teacher_e0.parquet")))[0]
    return {"run_id": run.run_id, "alpha_dyn": float(params["idh.alpha_dyn"]), "w_dyn": float(params["idh.w_dyn"]),
            "head": params["idh.head"] == "True", "seed": int(tags[SEED_TAG]), "walks": tags.get(WALKS) == "yes",
            "folder": os.path.basename(folder), "minutes": (run.record["end_time"] - run.record["start_time"]) / 60000.0,
            **cm.log_objectives(log), **dict(zip(cm.GAIT, gait))}


def map_rows(design: MapDesign, sources: list) -> tuple[pd.DataFrame, list[str], dict]:
    """(one row per counted teacher, the (point, seed) pairs without one, {folder: (runs, files, bytes)}) of the
    results folders ``sources`` (``lab.results.read.ResultSet``, the map's own first)."""
    wanted, have, rows, sizes = set(design.trials), set(), [], {}
    for rs in sources:
        sizes[rs.folder] = rs.size()
        gait = gait_covariates([r.as_mlflow_run() for r in rs.runs if r.kind == "teacher"], rs)
        for run in rs.runs:
            tags, params = run.record["tags"], run.record["params"]
            if run.kind != "teacher" or run.record["status"] != "FINISHED" or tags.get(PROFILE_TAG) != design.profile:
                continue
            key = (float(params["idh.alpha_dyn"]), float(params["idh.w_dyn"]), params["idh.head"] == "True",
                   int(tags[SEED_TAG]))
            if key in wanted and key not in have and glob.glob(os.path.join(run.folder, "logs", "*_teacher_e0.parquet")):
                have.add(key)
                rows.append(_teacher_row(run, rs.folder, gait.get(run.run_id, (float("nan"),) * len(cm.GAIT))))
    missing = [f"{cm.point_label(k[:3])} seed {k[3]}" for k in sorted(wanted - have, key=str)]
    columns = ["run_id", "alpha_dyn", "w_dyn", "head", "seed", "walks", "folder", "minutes", *cm.METRICS, *cm.GAIT]
    return pd.DataFrame(rows, columns=columns), missing, sizes


def summary_markdown(design: MapDesign, df: pd.DataFrame, missing: list[str], sizes: dict) -> str:
    trained = df[df["folder"] == design.own_folder]
    reused = [os.path.basename(f) for f in sizes if os.path.basename(f) != design.own_folder]
    parts = [f"The map holds {len(df)} of its {len(design.trials)} teachers ({int(df['walks'].sum())} walk at "
             f"evaluation seeds 0-2): {len(df) - len(trained)} reused from {', '.join(reused) or 'no folder'}, "
             f"{len(trained)} trained for it ({trained['minutes'].sum() / 60:.1f} h of MLflow run time, "
             f"{int(trained['walks'].sum())} of them walk)."]
    if missing:
        parts.append(f"Not yet made: {len(missing)} ({'; '.join(missing[:6])}{'; ...' if len(missing) > 6 else ''}).")
    for folder, (runs, files, size) in sizes.items():
        parts.append(f"{os.path.basename(folder)}: {runs} runs, {files} files, {size / 1e6:.1f} MB.")
    return " ".join(parts) + "\n"


def importances(rows: pd.DataFrame | None) -> dict[str, float] | None:
    """Optuna's fANOVA importances of ``coefficient_map.importance_rows`` (one trial a teacher, its params alpha_dyn,
    log10|w_dyn| and seed, its value the metric); None without rows."""
    if rows is None:
        return None
    import optuna  # here, not above: the tables and figures of a report do not need it
    from optuna.distributions import FloatDistribution, IntDistribution
    from optuna.importance import FanovaImportanceEvaluator, get_param_importances

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    study = optuna.create_study(direction="minimize")
    dists = {"alpha_dyn": FloatDistribution(0.0, max(1e-9, float(rows["alpha_dyn"].max()))),
             "log10_abs_w_dyn": FloatDistribution(float(rows["log10_abs_w_dyn"].min()) - 1e-9,
                                                  float(rows["log10_abs_w_dyn"].max()) + 1e-9),
             "seed": IntDistribution(int(rows["seed"].min()), int(rows["seed"].max()) + 1)}
    for _, r in rows.iterrows():
        study.add_trial(optuna.trial.create_trial(
            params={"alpha_dyn": float(r["alpha_dyn"]), "log10_abs_w_dyn": float(r["log10_abs_w_dyn"]),
                    "seed": int(r["seed"])}, distributions=dists, value=float(r["value"])))
    return dict(get_param_importances(study, evaluator=FanovaImportanceEvaluator(seed=IMPORTANCE_SEED)))


def _importance_markdown(df: pd.DataFrame) -> str:
    rows = cm.importance_rows(df)
    return cm.importance_markdown(importances(rows), 0 if rows is None else len(rows), IMPORTANCE_SEED)


def map_report(design: MapDesign, sources: list, out_dir: str) -> dict:
    """The map's tables (Markdown), figures and run table in ``out_dir`` from the results folders ``sources``;
    returns {"written", "blocks"}."""
    df, missing, sizes = map_rows(design, sources)
    if df.empty:
        raise UserInputError(f"study {design.name}: none of its teachers is in "
                             f"{', '.join(rs.folder for rs in sources)} with a robot log; run `lab sweep --study "
                             f"{design.name}` first")
    os.makedirs(out_dir, exist_ok=True)
    so_far = f"So far, with {len(df)} of its {len(df) + len(missing)} teachers: " if missing else ""
    blocks = {"map_summary": summary_markdown(design, df, missing, sizes),
              "map_verdict": so_far + cm.verdict_markdown(df), "map_points": cm.points_markdown(df),
              "map_slopes": cm.slopes_markdown(df), "map_importance": _importance_markdown(df)}
    written = [write_text(os.path.join(out_dir, f"{name}.md"), text) for name, text in blocks.items()]
    written.append(write_text(os.path.join(out_dir, "map_runs.csv"), df.to_csv(index=False, float_format="%.6g")))
    written += cm.dose_response_figure(df, os.path.join(out_dir, "dose_response"))
    written += cm.pareto_figure(df, os.path.join(out_dir, "pareto"))
    index = [f"# Coefficient map: {design.name}", "", blocks["map_summary"], blocks["map_verdict"],
             "![dose-response](dose_response.png) ([PDF](dose_response.pdf))", "",
             "![Pareto front](pareto.png) ([PDF](pareto.pdf))", "", blocks["map_points"], blocks["map_slopes"],
             blocks["map_importance"], "Every teacher: [map_runs.csv](map_runs.csv)."]
    written.append(write_text(os.path.join(out_dir, "index.md"), "\n".join(index) + "\n"))
    return {"written": written, "blocks": blocks}
