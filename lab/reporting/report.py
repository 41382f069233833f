"""`lab report`: tables and figures from MLflow runs and robot logs; ``--all`` writes the whole bundle."""

from __future__ import annotations

import json
import os
import time

from lab.store import tracking
from lab.store.paths import data_dir
from lab.config.schema import EVALUATION_SEEDS
from lab.reporting.report_data import filter_where, gait_covariates, histories, one_setup_per_config, select_runs
from lab.reporting.study_rows import store_students, study_rows
from lab.store.run_record import (CONFIG_HASH_TAG, CONFIG_TAG, GIT_SHA_TAG, KIND_TAG, PROFILE_TAG, SEED_TAG,
                                  SELECTED_ITERATION, WALKS)
from reports.figures import curves_figure, real_robot_figure
from reports.gait_adjusted import adjusted_rows
from reports import paper_values
from reports.paper_comparison import comparison_markdown, comparison_rows
from reports.real_robot import (CONFIG_LABELS, logs_of, measure_logs, read_logs, real_robot_robust_table,
                                real_robot_table)
from reports.paper_values import CONVERGED_WINDOW
from reports.reward_table import reward_cells, reward_robust_table, reward_table, window_markdown
from reports.study_runs import study_runs_csv, study_runs_markdown
from reports.tables import RENDERERS
from trainers.atomic import atomic_path
from trainers.errors import UserInputError

MAKE_RUNS = {"baseline": "make baseline", "no_aux": "make no_aux", "with_aux": "make with_aux"}


def default_logs_dir() -> str:
    return str(data_dir() / "logs")


def write_text(path: str, text: str) -> str:
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(text)
    return path


def _runs_hist(run_ids=None, experiment=None, study=None, require_all=False, source=None, where=()):
    """Finished teachers and their histories, from the store or from ``source`` (a ``lab.results.read.ResultSet``)."""
    runs = source.select(run_ids, study) if source else select_runs(run_ids, experiment, study)
    if runs and where:
        runs = filter_where(runs, where)
        if not runs:
            raise UserInputError(f"no finished training run matches --where {' '.join(where)}")
    if not runs:
        raise UserInputError("no finished training runs found; make them with `make baseline no_aux with_aux` "
                             "(or `lab train --config NAME`)")
    setups = one_setup_per_config(runs)
    full = source.histories(runs) if source else histories(runs)
    hist = up_to_selection(full, runs)
    hist.attrs["setups"] = setups
    hist.attrs["iterations"] = iterations_trained(full)
    if require_all:
        for config in CONFIG_LABELS:
            if config not in set(hist["config"]):
                raise UserInputError(f"no finished runs of configuration {config}; make them with "
                                     f"`{MAKE_RUNS[config]}` (or `lab train --config {config}`)")
    return runs, hist


def iterations_trained(hist) -> dict[str, int]:
    """Each run's iterations trained, ``train/mean_reward``'s last step + 1 (logged once an iteration, 0-based),
    from its whole history (the iterations after a selected checkpoint count: they were paid for)."""
    rewards = hist[hist["metric"] == "train/mean_reward"]
    return {rid: int(step) + 1 for rid, step in rewards.groupby("run_id")["step"].max().items()}


def walk_note(runs) -> str:
    """The caption sentence naming the teachers whose end-of-run walk-check says they do not walk (tag
    ``idh.walks`` = no): kept in their configuration's cells, never averaged in silently ("" when every one walks)."""
    failed = sorted((r.data.tags.get(CONFIG_TAG, "?"), int(r.data.tags.get(SEED_TAG, -1)), r.info.run_id)
                    for r in runs if r.data.tags.get(WALKS) == "no")
    return _failures_note("Teachers", failed, len(runs))


def student_walk_note(rows) -> str:
    """The caption sentence naming the students (``reports.study_runs`` rows) whose walk-check says they do not
    walk: their robot logs stay in their configuration's cells, as a failed teacher's do ("" when every one walks)."""
    made = [r for r in rows if r.student]
    return _failures_note("Students", [(r.config, r.seed, r.student) for r in made if r.student_walks == "no"], len(made))


def _failures_note(who: str, failed: list[tuple[str, int, str]], of: int) -> str:
    """' Teachers that do not walk ...: 2 of 15, Baseline seed 2 (b3fcbda8), ...' for (config, seed, run id) in
    the order given; "" for none."""
    if not failed:
        return ""
    named = ", ".join(f"{CONFIG_LABELS.get(c, c)} seed {s} ({rid[:8]})" for c, s, rid in failed)
    return (f" {who} that do not walk at the evaluation seeds (idh.walks = no), counted in their columns: "
            f"{len(failed)} of {of}, {named}.")


def _noted(table, note: str):
    table.caption += note
    return table


def up_to_selection(hist, runs):
    """Each run's history up to its selected checkpoint's iteration (tag ``idh.selected_iteration``, 1-based;
    lab/training/checkpoint_selection.py): the reward table's last K iterations are the K before the run's policy.
    Metrics logged after the selection at that iteration's step (the end-of-run walk-check) are kept."""
    cut = {r.info.run_id: int(r.data.tags[SELECTED_ITERATION]) - 1 for r in runs if SELECTED_ITERATION in r.data.tags}
    if not cut or hist.empty:
        return hist
    limit = hist["run_id"].map(cut)
    return hist[limit.isna() | (hist["step"] <= limit)].reset_index(drop=True)


def _logs(logs, source) -> list[str]:
    """The robot logs to read: a results folder's (none: one line naming it), else --logs or <data>/logs."""
    if source is None:
        return logs or [default_logs_dir()]
    files = source.log_files()
    if not files:
        raise UserInputError(f"results folder {source.folder} holds no robot logs (runs/*/logs/*.parquet); export "
                             f"its runs after `lab eval --run RUN --out <data>/logs/NAME.parquet` wrote theirs")
    return files


def table_text(name: str, fmt: str, run_ids=None, experiment=None, study=None, logs=None,
               last_k=CONVERGED_WINDOW, pvalues=False, torque_safe_frac=0.8, torque_rate_safe=300.0, source=None,
               where=(), policy: str | None = None) -> str:
    render, _ = RENDERERS[fmt]
    if name in ("rewards", "rewards_iqm"):
        runs, hist = _runs_hist(run_ids, experiment, study, source=source, where=where)
        table = reward_table(hist, last_k, pvalues) if name == "rewards" else reward_robust_table(hist, last_k)
        return render(_noted(table, walk_note(runs)))
    measured = measure_logs(_logs(logs, source), torque_safe_frac, torque_rate_safe, policy)
    return render(real_robot_robust_table(measured) if name == "real_robot_iqm" else real_robot_table(measured)[0])


def figure(name: str, out_dir: str, run_ids=None, experiment=None, study=None, logs=None, window=250,
           source=None, where=(), policy: str | None = None) -> list[str]:
    if name == "curves":
        _, hist = _runs_hist(run_ids, experiment, study, source=source, where=where)
        return curves_figure(hist, os.path.join(out_dir, "curves"))
    paths = _logs(logs, source)
    by_config = {}
    for _, log in logs_of(read_logs(paths), policy, paths):
        by_config.setdefault(log.meta.configuration, log)
    return real_robot_figure(by_config, os.path.join(out_dir, "real_robot"), window)


def gait_videos(runs, out_dir: str, source=None, steps: int | None = None) -> tuple[list[str], list[str]]:
    """One GIF per configuration, ``gait_<config>.gif`` in ``out_dir``: its lowest seed's teacher on the paper's
    protocol (``lab.replay.video.gait_gif``), rendered from the store's run, or copied from a results folder's
    ``gait.gif``. Returns (files written, index lines)."""
    import shutil

    from lab.replay.video import GAIT_GIF, GAIT_STEPS, gait_gif

    written, lines = [], []
    for config in CONFIG_LABELS:
        ours = sorted((r for r in runs if r.data.tags.get(CONFIG_TAG) == config),
                      key=lambda r: int(r.data.tags.get(SEED_TAG, 0)))
        if not ours:
            continue
        run, path = ours[0], os.path.join(out_dir, f"gait_{config}.gif")
        label = f"{config} seed {run.data.tags.get(SEED_TAG)} ({run.info.run_id[:8]})"
        if source is not None:
            gif = os.path.join(source.folder, "runs", run.info.run_id, GAIT_GIF)
            if not os.path.isfile(gif):
                lines.append(f"- {label}: no {GAIT_GIF} in the results folder (exported with --no-video)")
                continue
            shutil.copyfile(gif, path)
        else:
            gait_gif(run.info.run_id, path, steps or GAIT_STEPS)
        written.append(path)
        lines.append(f"- {label}: ![{config}]({os.path.basename(path)})")
    return written, lines


def _measure(logs: list[str], policy: str | None):
    """(the logs' metrics of the tables: the students' where both kinds are there, else ``policy``'s or every log's;
    the teachers' beside them, or None; whether both kinds were there), with one line for a configuration without
    logs."""
    pairs = read_logs(logs)  # every log read once: the metric tables, the comparison, the figure, the manifest
    split = policy is None and {"teacher", "student"} <= {log.meta.policy for _, log in pairs}
    measured = measure_logs(logs, policy="student" if split else policy, pairs=pairs)
    teachers = measure_logs(logs, policy="teacher", pairs=pairs) if split else None
    for config in CONFIG_LABELS:
        if config not in measured.logs and split:
            raise UserInputError(f"no robot logs of a {config} student in {', '.join(logs)} (its teachers have "
                                 f"some); make them with `lab eval --policy DIR/policy.onnx --out "
                                 f"{logs[0]}/{config}_student.parquet`, or report one kind with --policy teacher")
        if config not in measured.logs:
            raise UserInputError(f"no robot logs of configuration {config} in {', '.join(logs)}; make them with "
                                 f"`lab eval --run RUN_ID --out {logs[0]}/{config}.parquet`")
    return measured, teachers, split


def _write_tables(tables: dict, out_dir: str, written: list[str]) -> dict[str, str]:
    """Every table in every format into ``out_dir``; the Markdown of each (index.md shows them)."""
    md = {}
    for fmt, (render, ext) in RENDERERS.items():
        for name, table in tables.items():
            text = render(table)
            if fmt == "md":
                md[name] = text
            written.append(write_text(os.path.join(out_dir, f"{name}.{ext}"), text))
    return md


def _paper_markdown(hist, last_k: int, measured, gait: dict, rows: list, note: str, students_note: str,
                    of_students: bool, source) -> dict[str, str]:
    """Each row of the paper's tables against ours (its change vs baseline, ours, the gait-adjusted change, a
    verdict), the reward window's sentence and the runs table: RESULTS.md's blocks beside the tables."""
    rewards = reward_cells(hist, last_k)[0]
    return {
        "paper_rewards": comparison_markdown("Table III (rewards)", comparison_rows(
            rewards, paper_values.TABLE_III, paper_values.CONFIGS, CONFIG_LABELS, adjusted_rows(rewards, gait)), note),
        "paper_real_robot": comparison_markdown("Table IV (robot logs of the students)" if of_students else
                                                "Table IV (robot logs)", comparison_rows(
            measured.cells(), paper_values.TABLE_IV, paper_values.CONFIGS, CONFIG_LABELS,
            adjusted_rows(measured.cells(), gait)), students_note),
        "reward_window": window_markdown(last_k),
        "study_runs": study_runs_markdown(rows, EVALUATION_SEEDS, source.size() if source else None),
    }


def _manifest(runs, measured, teachers, last_k: int, source) -> dict:
    return {
        "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "source": source.folder if source else tracking.redact(tracking.tracking_uri()),
        "last_k": last_k,
        "runs": [{"run_id": r.info.run_id, "config": r.data.tags.get(CONFIG_TAG),
                  "seed": r.data.tags.get(SEED_TAG), "git_sha": r.data.tags.get(GIT_SHA_TAG),
                  "config_hash": r.data.tags.get(CONFIG_HASH_TAG), "profile": r.data.tags.get(PROFILE_TAG)}
                 for r in runs],
        "logs": [{"path": f, "configuration": lg.meta.configuration, "run_id": lg.meta.run_id, "policy": lg.meta.policy,
                  "source": lg.meta.source, "rate_hz": lg.meta.rate_hz, "steps": len(lg.frame)}
                 for m in filter(None, (measured, teachers))
                 for c in m.order for f, lg in zip(m.files[c], m.logs[c])],
    }


def _index(runs, manifest: dict, md: dict, paper_md: dict, whose: str, teachers: bool) -> list[str]:
    index = ["# Report", "",
             f"Runs: {len(runs)}; robot logs: {len(manifest['logs'])} (details: [manifest.json](manifest.json)).",
             "", "## Reward Improvements with Dynamics Reward", "", md["rewards"],
             "Also: [rewards.tex](rewards.tex), [rewards.csv](rewards.csv).", "",
             md["rewards_iqm"],
             "Also: [rewards_iqm.tex](rewards_iqm.tex), [rewards_iqm.csv](rewards_iqm.csv).", "",
             f"## Performance Metrics Comparison (robot logs{whose})", "", md["real_robot"],
             "Also: [real_robot.tex](real_robot.tex), [real_robot.csv](real_robot.csv).", "",
             md["real_robot_iqm"],
             "Also: [real_robot_iqm.tex](real_robot_iqm.tex), [real_robot_iqm.csv](real_robot_iqm.csv).", ""]
    if teachers:
        index += ["## Performance Metrics Comparison (robot logs of the teachers)", "", md["real_robot_teachers"],
                  "Also: [real_robot_teachers.tex](real_robot_teachers.tex), [real_robot_teachers.csv]"
                  "(real_robot_teachers.csv).", "", md["real_robot_teachers_iqm"], "Also: [real_robot_teachers_iqm.tex]"
                  "(real_robot_teachers_iqm.tex), [real_robot_teachers_iqm.csv](real_robot_teachers_iqm.csv).", ""]
    return index + ["## Runs", "", paper_md["study_runs"], "Also: [study_runs.csv](study_runs.csv).", "",
                    "## Against the paper", "", paper_md["paper_rewards"], paper_md["paper_real_robot"],
                    "## Training curves", "", "![curves](curves.png) ([PDF](curves.pdf))", "",
                    "## Robot-log window", "", "![real robot](real_robot.png) ([PDF](real_robot.pdf))", ""]


def report_all(out_dir: str, run_ids=None, experiment=None, study=None, logs=None, last_k=CONVERGED_WINDOW,
               log_to_mlflow: bool = True, source=None, videos: bool = True, video_steps: int | None = None,
               where=(), policy: str | None = None) -> dict:
    """Every table (all formats) and figure, index.md and manifest.json in ``out_dir``, and with ``videos`` a
    gait GIF per configuration (``gait_videos``); logged to MLflow (not when the runs come from a results
    folder, ``source``: no store is involved then). The metric tables and the paper comparison come from the
    logs of ``policy``; left None, from every log, or where both teachers' and students' logs are present
    (the paper's study), from the students' (what the paper measured), with the teachers' tables beside."""
    logs = _logs(logs, source)
    runs, hist = _runs_hist(run_ids, experiment, study, require_all=True, source=source, where=where)
    measured, teachers, split = _measure(logs, policy)
    tables = {"rewards": reward_table(hist, last_k, pvalues=True), "rewards_iqm": reward_robust_table(hist, last_k),
              "real_robot": real_robot_table(measured)[0], "real_robot_iqm": real_robot_robust_table(measured)}
    if teachers is not None:
        tables.update(real_robot_teachers=real_robot_table(teachers)[0],
                      real_robot_teachers_iqm=real_robot_robust_table(teachers))
    students = source.students() if source else store_students({r.info.run_id for r in runs})
    rows = study_rows(runs, students, hist.attrs["iterations"])
    gait = gait_covariates([*runs, *students], source)  # each run's footfall correlations: the adjusted column
    note = walk_note(runs)
    # the students' robot-log tables name the students that fall too (the teachers' note: whose students they are)
    of_students = split or policy == "student"
    students_note = note + student_walk_note(rows) if of_students else note
    tables = {name: _noted(table, students_note if name in ("real_robot", "real_robot_iqm") else note)
              for name, table in tables.items()}
    written: list[str] = []
    md = _write_tables(tables, out_dir, written)
    paper_md = _paper_markdown(hist, last_k, measured, gait, rows, note, students_note, of_students, source)
    for name, text in paper_md.items():
        written.append(write_text(os.path.join(out_dir, f"{name}.md"), text))
    written.append(write_text(os.path.join(out_dir, "study_runs.csv"), study_runs_csv(rows)))
    written += curves_figure(hist, os.path.join(out_dir, "curves"))
    written += real_robot_figure({c: lgs[0] for c, lgs in measured.logs.items()}, os.path.join(out_dir, "real_robot"))
    manifest = _manifest(runs, measured, teachers, last_k, source)
    written.append(write_text(os.path.join(out_dir, "manifest.json"), json.dumps(manifest, indent=2)))
    whose = " (students)" if split else f" ({policy}s)" if policy else ""
    index = _index(runs, manifest, md, paper_md, whose, teachers is not None)
    if videos:
        gifs, lines = gait_videos(runs, out_dir, source, video_steps)
        written += gifs
        index += ["## Gait (each configuration's lowest seed, the paper's protocol: 5 s at +0.6 m/s, 5 s at -0.6)",
                  "", *lines, ""]
    written.append(write_text(os.path.join(out_dir, "index.md"), "\n".join(index)))
    if log_to_mlflow and source is None:
        c = tracking.client()
        run = c.create_run(tracking.experiment_id("idh-reports"), run_name="report",
                           tags={KIND_TAG: "report", "idh.runs": ",".join(r.info.run_id for r in runs)[:5000]})
        c.log_artifacts(run.info.run_id, out_dir, "report")
        c.set_terminated(run.info.run_id, "FINISHED")
        manifest["mlflow_run_id"] = run.info.run_id
    return {"written": written, "manifest": manifest}
