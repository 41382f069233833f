"""`lab report --study NAME` of a coefficient map (a study file of ``kind = "map"``): its teachers read from the
committed results folders alone (the map's own and those it ``reuses``), analysed by reports/coefficient_map.py.

A teacher counts when it is a FINISHED teacher of the study's profile whose (alpha_dyn, w_dyn, head) is one of the
map's points and whose seed is one of that point's; its robot log is its folder's ``logs/*_teacher_e0.parquet``
(evaluation seed 0). A point or seed without one is named in the summary as missing, never filled in.
"""

from __future__ import annotations

import glob
import os

import pandas as pd

from lab.reporting.report import write_text
from lab.store.results import ResultSet
from lab.store.run_record import PROFILE_TAG, SEED_TAG, WALKS
from lab.sweep.map_design import map_trials
from lab.sweep.spec import StudySpec
from reports import coefficient_map as cm
from reports.gait_adjusted import COVARIATES
from trainers.errors import UserInputError

BLOCKS = ("map_summary", "map_verdict", "map_points", "map_slopes", "map_importance")  # docs/coefficient_map.md


def _folders(spec: StudySpec, source: str | None) -> list[str]:
    """The map's folder (``--from``, else the study's ``results`` once it exists) and the folders it reuses."""
    own = source or (spec.results if os.path.isfile(os.path.join(spec.results or "", "manifest.json")) else None)
    folders = [f for f in [own, *spec.reuses] if f]
    for f in folders:
        if not os.path.isfile(os.path.join(f, "manifest.json")):
            raise UserInputError(f"study {spec.name}: results folder {f} has no manifest.json (export the map's "
                                 f"teachers there, `lab sweep --study {spec.name}` does)")
    return list(dict.fromkeys(folders))


def map_rows(spec: StudySpec, source: str | None = None) -> tuple[pd.DataFrame, list[str], dict]:
    """(one row per counted teacher, the (point, seed) pairs without one, {folder: (runs, files, bytes)})."""
    wanted = {(p.alpha_dyn, p.w_dyn, p.head, s) for p, s in map_trials(spec)}
    rows, sizes = [], {}
    for folder in _folders(spec, source):
        rs = ResultSet(folder)
        sizes[folder] = rs.size()
        for run in rs.runs:
            tags, params = run.record["tags"], run.record["params"]
            if run.kind != "teacher" or run.record["status"] != "FINISHED" or tags.get(PROFILE_TAG) != spec.profile:
                continue
            key = (float(params["idh.alpha_dyn"]), float(params["idh.w_dyn"]), params["idh.head"] == "True",
                   int(tags[SEED_TAG]))
            if key not in wanted or any((r["alpha_dyn"], r["w_dyn"], r["head"], r["seed"]) == key for r in rows):
                continue
            logs = sorted(glob.glob(os.path.join(run.folder, "logs", "*_teacher_e0.parquet")))
            if not logs:
                continue
            m = run.metrics
            gait = {name: float(m[m["key"] == key_]["value"].mean()) if (m["key"] == key_).any() else float("nan")
                    for name, key_ in zip(cm.GAIT, COVARIATES)}
            rows.append({"run_id": run.run_id, "alpha_dyn": key[0], "w_dyn": key[1], "head": key[2], "seed": key[3],
                         "walks": tags.get(WALKS) == "yes", "folder": os.path.basename(folder),
                         "minutes": (run.record["end_time"] - run.record["start_time"]) / 60000.0,
                         **cm.log_objectives(logs[0]), **gait})
    have = {(r["alpha_dyn"], r["w_dyn"], r["head"], r["seed"]) for r in rows}
    missing = [f"{cm.point_label(k[:3])} seed {k[3]}" for k in sorted(wanted - have, key=str)]
    columns = ["run_id", "alpha_dyn", "w_dyn", "head", "seed", "walks", "folder", "minutes", *cm.METRICS, *cm.GAIT]
    return pd.DataFrame(rows, columns=columns), missing, sizes


def summary_markdown(spec: StudySpec, df: pd.DataFrame, missing: list[str], sizes: dict) -> str:
    trained = df[df["folder"] == os.path.basename(spec.results)] if spec.results else df.iloc[0:0]
    parts = [f"The map holds {len(df)} of its {len(map_trials(spec))} teachers ({int(df['walks'].sum())} walk at "
             f"evaluation seeds 0-2): {len(df) - len(trained)} reused from "
             f"{', '.join(os.path.basename(f) for f in spec.reuses) or 'no folder'}, {len(trained)} trained for it "
             f"({trained['minutes'].sum() / 60:.1f} h of MLflow run time, "
             f"{int(trained['walks'].sum())} of them walk)."]
    if missing:
        parts.append(f"Not yet made: {len(missing)} ({'; '.join(missing[:6])}{'; ...' if len(missing) > 6 else ''}).")
    for folder, (runs, files, size) in sizes.items():
        parts.append(f"{os.path.basename(folder)}: {runs} runs, {files} files, {size / 1e6:.1f} MB.")
    return " ".join(parts) + "\n"


def map_report(spec: StudySpec, out_dir: str, source: str | None = None) -> dict:
    """The map's tables (Markdown), figures and run table in ``out_dir``; returns {"written", "blocks"}."""
    df, missing, sizes = map_rows(spec, source)
    if df.empty:
        raise UserInputError(f"study {spec.name}: none of its teachers is in {', '.join(_folders(spec, source))} "
                             f"with a robot log; run `lab sweep --study {spec.name}` first")
    os.makedirs(out_dir, exist_ok=True)
    so_far = f"So far, with {len(df)} of its {len(df) + len(missing)} teachers: " if missing else ""
    blocks = {"map_summary": summary_markdown(spec, df, missing, sizes), "map_verdict": so_far + cm.verdict_markdown(df),
              "map_points": cm.points_markdown(df), "map_slopes": cm.slopes_markdown(df),
              "map_importance": cm.importance_markdown(df)}
    written = []
    for name, text in blocks.items():
        written.append(write_text(os.path.join(out_dir, f"{name}.md"), text))
    written.append(write_text(os.path.join(out_dir, "map_runs.csv"), df.to_csv(index=False, float_format="%.6g")))
    written += cm.dose_response_figure(df, os.path.join(out_dir, "dose_response"))
    written += cm.pareto_figure(df, os.path.join(out_dir, "pareto"))
    index = [f"# Coefficient map: {spec.name}", "", blocks["map_summary"], blocks["map_verdict"],
             "![dose-response](dose_response.png) ([PDF](dose_response.pdf))", "",
             "![Pareto front](pareto.png) ([PDF](pareto.pdf))", "", blocks["map_points"], blocks["map_slopes"],
             blocks["map_importance"], "Every teacher: [map_runs.csv](map_runs.csv)."]
    written.append(write_text(os.path.join(out_dir, "index.md"), "\n".join(index) + "\n"))
    return {"written": written, "blocks": blocks}

