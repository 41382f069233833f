"""`lab results import`: a results folder's runs into the store, all or nothing (module doc of
lab/results/__init__.py)."""

from __future__ import annotations

import glob
import os
import shutil

import torch

from lab.results.read import ExportedRun, read_runs
from lab.store import tracking
from lab.store.half_imports import IMPORTING_TAG, _owner, half_imports
from lab.store.paths import data_dir, runs_dir
from lab.store.run_record import (ADAPTATION_KIND, ADAPTATION_RUN_TAG, ADAPTED_TEACHER, LOCAL_DIR_TAG,
                                  SELECTED_CHECKPOINT, SOURCE_RUN_ID, TEACHER_TAG, present_run)
from trainers.errors import UserInputError


def _discard(c, run_ids: list[str], files: list[str]) -> None:
    """Undo an import's writes: its runs deleted from the store (no search, `lab runs` or report sees them), their
    working folders and the robot logs it copied removed."""
    for rid in run_ids:
        c.delete_run(rid)
        shutil.rmtree(runs_dir() / rid, ignore_errors=True)
    for path in files:
        if os.path.isfile(path):
            os.remove(path)


def repair_half_imports(c) -> list[str]:
    """Delete the runs of imports that were cut off (``half_imports``), so that the next import makes them whole;
    return their ids."""
    stale = half_imports(c)
    _discard(c, [r.info.run_id for r in stale], [])
    return [r.info.run_id for r in stale]


def import_results(folder: str) -> list[tuple[str, str, str]]:
    """Restore a results folder's runs into the current store (module doc); (exported id, store id,
    "imported" | "present") per run. All or nothing: the folder is checked whole first (``verify``), the runs an
    earlier import left half-made are repaired, then each run is written tagged with this process
    (``IMPORTING_TAG``); any error deletes every run this import made and the files it wrote, and the runs are
    published (ended, untagged) together at the end."""
    runs = read_runs(folder, importable=True)
    c = tracking.client()
    repaired = repair_half_imports(c)
    if repaired:
        print(f"repaired {len(repaired)} run(s) an earlier import left half-made "
              f"({', '.join(r[:8] for r in repaired)}): deleted, imported anew below", flush=True)
    new_ids: dict[str, str] = {}
    made: list[str] = []
    copied: list[str] = []
    out = []
    owner = _owner()
    try:
        for run in runs:
            present = present_run(c, run.run_id)
            if present:
                new_ids[run.run_id] = present
                copied += _restore_logs(run)  # this copy may carry logs the present one (e.g. from another folder) lacked
                out.append((run.run_id, present, "present"))
                continue
            rid = _import_run(c, run, new_ids, owner, made)
            copied += _restore_logs(run)
            out.append((run.run_id, rid, "imported"))
        for run in runs:  # publish: every run whole, each ended as it was exported
            rid = new_ids[run.run_id]
            if rid in made:
                c.set_terminated(rid, run.record["status"], run.record["end_time"])
                c.delete_tag(rid, IMPORTING_TAG)
    except BaseException:
        _discard(c, made, copied)
        raise
    return out


def _import_run(c, run: ExportedRun, new_ids: dict[str, str], owner: str, made: list[str]) -> str:
    """Create one exported run in the store (RUNNING, tagged with its importer until ``import_results`` publishes
    it); its id is appended to ``made`` as soon as it exists."""
    from mlflow.entities import Metric, Param

    rec = run.record
    tags = dict(rec["tags"])
    tags[SOURCE_RUN_ID] = run.run_id
    tags[IMPORTING_TAG] = owner
    teacher = tags.get(TEACHER_TAG)
    if teacher:
        tags[TEACHER_TAG] = new_ids.get(teacher) or present_run(c, teacher) or teacher
        tags["mlflow.parentRunId"] = tags[TEACHER_TAG]
    adaptation = tags.get(ADAPTATION_RUN_TAG)
    if adaptation:
        tags[ADAPTATION_RUN_TAG] = new_ids.get(adaptation) or present_run(c, adaptation) or adaptation
    created = c.create_run(tracking.experiment_id(rec["experiment"]), run_name=rec["run_name"],
                           start_time=rec["start_time"], tags={k: v for k, v in tags.items() if k != LOCAL_DIR_TAG})
    rid = created.info.run_id
    made.append(rid)
    new_ids[run.run_id] = rid
    params = [Param(k, v) for k, v in rec["params"].items()]
    for i in range(0, len(params), 100):
        c.log_batch(rid, params=params[i:i + 100])
    metrics = [Metric(k, float(v), int(t), int(s)) for k, s, v, t in
               run.metrics[["key", "step", "value", "timestamp"]].itertuples(index=False)]
    for i in range(0, len(metrics), 1000):
        c.log_batch(rid, metrics=metrics[i:i + 1000])
    if run.kind == "teacher":
        local = runs_dir() / rid
        local.mkdir(parents=True, exist_ok=True)
        for name in ("resolved.json", "versions.json"):
            shutil.copy(os.path.join(run.folder, "config", name), local / name)
        saved = torch.load(os.path.join(run.folder, "policy.pt"), weights_only=True, map_location="cpu")
        name = rec["tags"].get(SELECTED_CHECKPOINT) or saved.get("checkpoint")
        if not isinstance(name, str) or not name.endswith(".pt"):
            raise UserInputError(f"{run.folder}/policy.pt names no checkpoint and the run no "
                                 f"{SELECTED_CHECKPOINT} tag; re-export the run")
        shutil.copy(os.path.join(run.folder, "policy.pt"), local / name)
        c.set_tag(rid, SELECTED_CHECKPOINT, name)
        c.set_tag(rid, LOCAL_DIR_TAG, str(local))
    elif run.kind == ADAPTATION_KIND:
        c.log_artifact(rid, os.path.join(run.folder, ADAPTED_TEACHER), os.path.dirname(ADAPTED_TEACHER))
    else:
        c.log_artifact(rid, os.path.join(run.folder, "student", "encoder.pt"), "student")
    return rid


def _restore_logs(run: ExportedRun) -> list[str]:
    """An exported run's robot logs into the data folder's logs/, where none of that name is yet; the paths
    written."""
    logs, written = data_dir() / "logs", []
    for log in glob.glob(os.path.join(run.folder, "logs", "*.parquet")):
        if not (logs / os.path.basename(log)).exists():
            logs.mkdir(parents=True, exist_ok=True)
            shutil.copy(log, logs / os.path.basename(log))
            written.append(str(logs / os.path.basename(log)))
    return written
