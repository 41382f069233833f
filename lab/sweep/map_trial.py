"""One trial of a coefficient map: the teacher of a (point, seed), its robot log, its export and its scores.

1. The teacher: a FINISHED teacher of exactly this setup and seed (its config hash: every key but the seed and the
   names, lab/config/io.py), this study's first, then one a ``reuses`` folder holds (the paper study's, imported),
   then any other (a free one, e.g. `lab train` with the same --set, joins the study; another study's stays its
   own); else `lab train`.
2. Its robot log of the paper's protocol at evaluation seed 0, ``[objective] eval_steps`` policy steps at 50 Hz
   (`lab eval --run`): the one already in ``<data>/logs`` (the paper study's ``C_sS_teacher_e0.parquet``), else
   ``<data>/logs/NAME_aA_wW_sS_teacher_e0.parquet``.
3. With ``results``: `lab results export` of the teacher with its log, unless a ``reuses`` folder holds it.
4. Its values (``map_design.OBJECTIVES``) from that log, and its constraint: walks (tag ``idh.walks``, the
   end-of-run walk-check at the evaluation seeds) or not.
Each step is skipped when what it makes exists, so the same `lab sweep` after `lab results import` of the map's and
the reused folders does only the missing work.
"""

from __future__ import annotations

import json
import os

from lab.config.io import config_hash
from lab.config.presets import resolve
from lab.results.export import run_logs
from lab.store import tracking
from lab.store.paths import data_dir
from lab.store.run_record import (CONFIG_HASH_TAG, KIND_TAG, SEED_TAG, SOURCE_RUN_ID, STUDY_TAG, TRIAL_TAG, WALKS,
                                  exported_id, present_run)
from lab.sweep import storage as sweep_storage
from lab.sweep.map_design import OBJECTIVES, MapPoint, set_walks, suggest_point
from lab.sweep.spec import StudySpec
from lab.sweep.stand_in import (STAND_IN_FALLS_FROM, STAND_IN_KIND, STAND_IN_SECONDS, stand_in_log,
                                stand_in_train)
from lab.sweep.student_stage import export_missing
from lab.sweep.trial import _check_not_taken_over, _heartbeat, start_trial
from reports.coefficient_map import log_objectives
from reports.robot_log import write
from trainers.errors import UserInputError, first_line

MAP_DEFAULTS = {"eval_steps": 10000}  # [objective] of a map: the paper's run length of the protocol


def _in_folders(exported: str, folders: list[str]) -> str | None:
    """The first of ``folders`` whose manifest lists run ``exported``."""
    for folder in folders:
        try:
            with open(os.path.join(folder, "manifest.json")) as f:
                if exported in json.load(f).get("runs", []):
                    return folder
        except (OSError, json.JSONDecodeError):
            continue
    return None


def find_teacher(spec: StudySpec, cfg) -> tuple[str | None, str]:
    """(run id, how it was found) of the FINISHED teacher of ``cfg``'s setup and seed (module doc, step 1)."""
    c = tracking.client()
    exp = c.get_experiment_by_name(spec.experiment)
    if exp is None:
        return None, ""
    kind = STAND_IN_KIND if spec.stand_in else "teacher"
    runs = c.search_runs([exp.experiment_id], f"tags.`{CONFIG_HASH_TAG}` = '{config_hash(cfg)}' and tags.`{SEED_TAG}` = "
                         f"'{cfg.run.seed}' and tags.`{KIND_TAG}` = '{kind}' and attributes.status = 'FINISHED'",
                         order_by=["attributes.start_time ASC"], max_results=100)
    ours = [r for r in runs if r.data.tags.get(STUDY_TAG) == spec.name]
    if ours:
        return ours[0].info.run_id, "this study's"
    for r in runs:
        folder = _in_folders(r.data.tags.get(SOURCE_RUN_ID, r.info.run_id), spec.reuses)
        if folder:
            return r.info.run_id, f"reused from {os.path.basename(folder)}"
    if runs:
        return runs[0].info.run_id, "free" if STUDY_TAG not in runs[0].data.tags else "another study's"
    return None, ""


def teacher_log(spec: StudySpec, point: MapPoint, run, eval_steps: int) -> str:
    """The robot log of ``run`` at evaluation seed 0 (module doc, step 2): found, or made now."""
    found = [p for name, p in run_logs(run, [str(data_dir() / "logs")]).items() if name.endswith("_teacher_e0.parquet")]
    if found:
        return found[0]
    name = f"{spec.name}_a{point.alpha_dyn:g}_w{point.w_dyn:g}_s{run.data.tags[SEED_TAG]}_teacher_e0.parquet"
    path = str(data_dir() / "logs" / name)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    if spec.stand_in:
        log = stand_in_log(point.alpha_dyn, point.w_dyn, int(run.data.tags[SEED_TAG]), exported_id(run))
    else:
        from lab.evaluation.evaluate import evaluate_run  # here: `lab sweep status` and stand-ins never roll out

        log = evaluate_run(run.info.run_id, eval_steps, 0, progress=False)
    write(log, path)
    return path


def run_map_trial(trial, spec: StudySpec, taken_over: list[int] | None = None,
                  lease: sweep_storage.WorkerLease | None = None) -> tuple[float, ...]:
    """Steps 1-4 of the module doc for the trial's (point, seed); its values in ``OBJECTIVES`` order."""
    import optuna

    start_trial(trial, taken_over, lease)
    point, seed = suggest_point(trial, spec)
    cfg = resolve(point.config, spec.profile, seed, list(spec.overrides) + list(point.overrides))
    tags = {STUDY_TAG: spec.name, TRIAL_TAG: str(trial.number)}
    c = tracking.client()
    try:
        run_id, how = find_teacher(spec, cfg)
        if run_id is None:
            if spec.stand_in:
                run_id = stand_in_train(cfg, spec.experiment, tags, float(spec.trainer.get("seconds", STAND_IN_SECONDS)),
                                        [], walks=abs(point.w_dyn) < STAND_IN_FALLS_FROM)
            else:
                from lab.training.train import train  # here: `lab sweep status` and stand-ins never train

                run_id = train(cfg, console=False, tags=tags, heartbeat=_heartbeat(trial, seed))
            how = "trained"
        elif how == "free":  # trained outside any study (e.g. `lab train --set ...`): it joins this one
            for key, value in tags.items():
                c.set_tag(run_id, key, value)
        print(f"trial {trial.number} ({point.label}, seed {seed}): teacher {run_id[:8]} ({how})", flush=True)
        _check_not_taken_over(trial, taken_over)
        run = c.get_run(run_id)
        log = teacher_log(spec, point, run, int(spec.objective.get("eval_steps", MAP_DEFAULTS["eval_steps"])))
        if spec.results and not _in_folders(exported_id(run), spec.reuses) and not spec.stand_in:
            export_missing([run_id], spec)
        values = log_objectives(log)
    except (optuna.TrialPruned, optuna.exceptions.UpdateFinishedTrialError):
        raise
    except Exception as exc:  # a training that diverged, a log that could not be made: this trial FAILED, in one line
        reason = first_line(exc, 500)
        trial.set_user_attr("failure", reason)
        print(f"trial {trial.number} failed: {reason}", flush=True)
        raise
    walks = run.data.tags.get(WALKS) == "yes"
    trial.set_user_attr("run", exported_id(run))
    trial.set_user_attr("walks", walks)
    set_walks(trial, walks)
    trial.set_user_attr("values", values)
    trial.set_user_attr("seeds_done", [seed])
    _check_not_taken_over(trial, taken_over)
    return tuple(values[k] for k in OBJECTIVES)


def check_reuses(spec: StudySpec) -> None:
    """One line, before any worker starts, when a folder the map reuses is missing or its teachers are not in
    this store: the map would train them again (hours) instead of reusing them."""
    c = tracking.client()
    for folder in spec.reuses:
        path = os.path.join(folder, "manifest.json")
        try:
            with open(path) as f:
                runs = json.load(f)["runs"]
        except (OSError, json.JSONDecodeError, KeyError, TypeError):
            raise UserInputError(f"study {spec.name}: reuses {folder}, which has no readable manifest.json") from None
        missing = [r for r in runs if present_run(c, r) is None]
        if missing:
            raise UserInputError(f"study {spec.name} reuses the teachers of {folder}, and {len(missing)} of its "
                                 f"{len(runs)} runs are not in this store; run `lab results import {folder}` first")
