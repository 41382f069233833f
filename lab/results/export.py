"""`lab results export`: runs written as plain files (module doc of lab/results/__init__.py), and the folder's
manifest."""

from __future__ import annotations

import glob
import json
import os
import shutil
import tempfile

import pandas as pd
import torch

from lab.results.verify import FORMAT, MANIFEST
from lab.store import tracking
from lab.store.paths import data_dir
from lab.store.run_record import (
    ADAPTATION_KIND, ADAPTATION_RUN_TAG, ADAPTED_TEACHER, CONFIG_HASH_TAG, CONFIG_TAG, KIND_TAG, LOCAL_DIR_TAG,
    PROFILE_TAG, SELECTED_BY, SELECTED_ITERATION, SOURCE_RUN_ID, TEACHER_TAG, WALKS, exported_id, load_run_config,
    run_or_none,
)
from trainers.atomic import atomic_path, file_sha256
from trainers.errors import UserInputError
from trainers.ppo.runner import POLICY_FORMAT


def runs_to_export(run_ids=None, study: str | None = None, experiment: str | None = None) -> list:
    """The runs named, or a study's finished teachers (tag idh.study) with their students, or an experiment's
    finished teachers and students."""
    c = tracking.client()
    if sum(x is not None and x != [] for x in (run_ids, study, experiment)) != 1:
        raise UserInputError("give --run ID (one or more), --study NAME or --experiment NAME")
    if run_ids:
        return [tracking.get_run(r) for r in run_ids]
    if experiment is not None:
        exp = c.get_experiment_by_name(experiment)
        if exp is None:
            raise UserInputError(f"no MLflow experiment {experiment!r}; `lab runs` lists the runs")
        runs = c.search_runs([exp.experiment_id], filter_string="tags.`idh.kind` != 'report'", max_results=5000)
    else:
        ids = [e.experiment_id for e in c.search_experiments()]
        runs = c.search_runs(ids, filter_string=f"tags.`idh.study` = '{study}'", max_results=5000) if ids else []
        tagged = {r.info.run_id for r in runs}  # the study's teachers, and students its student stage tagged
        if ids and tagged:
            runs += [s for s in c.search_runs(ids, filter_string="tags.`idh.kind` = 'student'", max_results=5000)
                     if s.data.tags.get(TEACHER_TAG) in tagged and s.info.run_id not in tagged]
    # a study's or an experiment's finished policies: a run cut off (KILLED, RUNNING) has no policy to export
    runs = [r for r in runs if r.data.tags.get(KIND_TAG) in ("teacher", ADAPTATION_KIND, "student")
            and r.info.status == "FINISHED"]
    if not runs:
        raise UserInputError(f"no teacher or student runs in {'study ' + study if study else 'experiment ' + experiment}")
    return runs


def _metrics_frame(c, run) -> pd.DataFrame:
    # sorted whole: a store returns a key's points of equal step in its own order (an import's differs)
    rows = sorted((key, m.step, m.value, m.timestamp) for key in run.data.metrics
                  for m in c.get_metric_history(run.info.run_id, key))
    return pd.DataFrame(rows, columns=["key", "step", "value", "timestamp"]).astype(
        {"key": str, "step": "int64", "value": "float64", "timestamp": "int64"})


def _exported_id_of(c, run_id: str) -> str:
    """``exported_id`` of the store's run ``run_id``; ``run_id`` itself when the store has no such run."""
    run = run_or_none(c, run_id)
    return run_id if run is None else exported_id(run)


def _run_json(c, run) -> dict:
    exp = c.get_experiment(run.info.experiment_id)
    # not the store's own: its mlflow.* tags, the id an import gave, the machine's folder of the run (an import
    # sets its own), so that an import exported again writes the same run.json
    tags = {k: v for k, v in run.data.tags.items()
            if not k.startswith("mlflow.") and k not in (SOURCE_RUN_ID, LOCAL_DIR_TAG)}
    for link in (TEACHER_TAG, ADAPTATION_RUN_TAG):
        if link in tags:
            tags[link] = _exported_id_of(c, tags[link])
    return {"format": FORMAT, "run_id": exported_id(run), "experiment": exp.name, "run_name": run.info.run_name,
            "status": run.info.status, "start_time": run.info.start_time, "end_time": run.info.end_time,
            "tags": tags, "params": dict(run.data.params)}


def _teacher_files(run, folder: str, logs_dirs: list[str], video_steps: int) -> None:
    from lab.evaluation.policies import checkpoint_path
    from trainers.ppo.runner import read_checkpoint

    rid = run.info.run_id
    _, local = load_run_config(rid)
    os.makedirs(os.path.join(folder, "config"))
    for name in ("resolved.json", "versions.json"):
        shutil.copy(os.path.join(local, name), os.path.join(folder, "config", name))
    path = checkpoint_path(rid, local)
    saved = read_checkpoint(path)
    torch.save({"format": POLICY_FORMAT, "actor_state_dict": saved["actor_state_dict"], "iter": saved["iter"],
                "checkpoint": os.path.basename(path), **({"curriculum": saved["curriculum"]} if "curriculum" in saved else {})},
               os.path.join(folder, "policy.pt"))
    m, t = run.data.metrics, run.data.tags
    walk = {"walks": t.get(WALKS), "selected_checkpoint": os.path.basename(path),
            **{k: t[k] for k in (SELECTED_ITERATION, SELECTED_BY) if k in t},
            "metrics": {k: v for k, v in m.items() if k.startswith(("walk/", "gait/", "validation/"))}}
    with open(os.path.join(folder, "walk.json"), "w") as f:
        json.dump(walk, f, indent=2, sort_keys=True)
    if video_steps:
        from lab.replay.video import GAIT_GIF, gait_gif

        gait_gif(rid, os.path.join(folder, GAIT_GIF), video_steps)
    _copy_logs(run, folder, logs_dirs)


def run_logs(run, logs_dirs: list[str]) -> dict[str, str]:
    """The robot logs of ``logs_dirs`` that ``run`` drove: file name -> path, found by the run id in their
    metadata (the store's id, or the exported one of a log that came with an import); not a robot log: skipped."""
    from reports.robot_log import read_meta

    ids, out = {run.info.run_id, exported_id(run)}, {}
    for logs_dir in logs_dirs:
        for log_path in sorted(glob.glob(os.path.join(logs_dir, "*.parquet"))):
            try:
                meta = read_meta(log_path)  # the schema's metadata: the samples are read once, when copied
            except UserInputError:
                continue  # not a robot log of ours: not this run's
            if meta.run_id in ids:
                out[os.path.basename(log_path)] = log_path
    return out


def _copy_logs(run, folder: str, logs_dirs: list[str]) -> None:
    """``run_logs`` into ``folder``/logs, each carrying the run's exported id."""
    from reports.robot_log import read, write

    for name, log_path in run_logs(run, logs_dirs).items():
        log = read(log_path)
        log.meta.run_id = exported_id(run)
        os.makedirs(os.path.join(folder, "logs"), exist_ok=True)
        write(log, os.path.join(folder, "logs", name))


def _student_files(run, folder: str, logs_dirs: list[str], video_steps: int) -> None:
    from lab.training.export import export

    c = tracking.client()
    os.makedirs(os.path.join(folder, "student"))
    with tempfile.TemporaryDirectory(prefix="idh-results-") as tmp:
        shutil.copy(c.download_artifacts(run.info.run_id, "student/encoder.pt", tmp),
                    os.path.join(folder, "student", "encoder.pt"))
    meta = export(run.info.run_id, os.path.join(folder, "student"))
    meta.update(student_run=exported_id(run), teacher_run=_exported_id_of(c, meta["teacher_run"]))
    with open(os.path.join(folder, "student", "policy.json"), "w") as f:
        json.dump(meta, f, indent=2)
    if video_steps:
        from lab.replay.video import GAIT_GIF, gait_gif

        gait_gif(run.data.tags[TEACHER_TAG], os.path.join(folder, "student", GAIT_GIF), video_steps,
                 student=os.path.join(folder, "student", "policy.onnx"))
    _copy_logs(run, folder, logs_dirs)


def _adaptation_files(run, folder: str) -> None:
    """A stored adaptation (lab/training/stored_adaptation.py): its adapted actor and generator state."""
    os.makedirs(os.path.join(folder, os.path.dirname(ADAPTED_TEACHER)))
    with tempfile.TemporaryDirectory(prefix="idh-results-") as tmp:
        shutil.copy(tracking.client().download_artifacts(run.info.run_id, ADAPTED_TEACHER, tmp),
                    os.path.join(folder, ADAPTED_TEACHER))


def is_exported(run, out: str, logs_dirs: list[str]) -> bool:
    """Whether the results folder ``out``'s manifest lists ``run`` (under ``exported_id``) with every robot log
    ``logs_dirs`` holds of it: false for a run never exported, one exported before its logs were made, or one
    whose folder was moved in but whose manifest write was cut off."""
    try:
        with open(os.path.join(out, MANIFEST)) as f:
            listed = {entry["file"] for entry in json.load(f)["files"]}
    except (OSError, json.JSONDecodeError, KeyError, TypeError):
        return False
    rel = f"runs/{exported_id(run)}"
    return f"{rel}/run.json" in listed and all(f"{rel}/logs/{name}" in listed for name in run_logs(run, logs_dirs))


def write_manifest(out: str, beside: tuple[str, ...] = ()) -> dict:
    """manifest.json over every file of the runs of the results folder ``out`` (``runs/*/``, sorted paths,
    sha256, bytes) and the files ``beside`` them (paths relative to ``out``: a shipped policy's COMMAND.txt); not a
    staging folder of an export in progress (``runs/.ID-*``), nor what else lives beside ``runs/``, e.g. the
    report `lab report --all --from out --out out/report` regenerates."""
    files = [{"file": rel, "sha256": file_sha256(os.path.join(out, rel)), "bytes": os.path.getsize(os.path.join(out, rel))}
             for rel in beside]
    for root, dirs, names in os.walk(os.path.join(out, "runs")):
        dirs[:] = [d for d in dirs if not d.startswith(".")]
        for name in names:
            path = os.path.join(root, name)
            files.append({"file": os.path.relpath(path, out), "sha256": file_sha256(path), "bytes": os.path.getsize(path)})
    files.sort(key=lambda f: f["file"])
    runs = sorted({f["file"].split("/")[1] for f in files if f["file"].startswith("runs/")})
    manifest = {"format": FORMAT, "runs": runs, "bytes": sum(f["bytes"] for f in files), "files": files}
    with atomic_path(os.path.join(out, MANIFEST)) as tmp, open(tmp, "w") as f:
        json.dump(manifest, f, indent=1)
    return manifest


def _setup(tags: dict, params: dict) -> tuple:
    """What names a teacher's point in a results folder: its configuration and ID-head coefficients."""
    return tags.get(CONFIG_TAG), params.get("idh.alpha_dyn"), params.get("idh.w_dyn")


def check_one_setup(runs: list, out: str) -> None:
    """A results folder holds the runs of one profile, and one setup (config hash) per configuration and
    coefficients (``_setup``): what `lab report --from` needs. UserInputError with one line, before anything is
    written, for a run that would break that (say, a smoke teacher exported into a cpu-profile study's folder)."""
    have_profiles: dict[str, str] = {}
    have_hashes: dict[tuple, tuple[str, str]] = {}
    for path in sorted(glob.glob(os.path.join(out, "runs", "*", "run.json"))):
        try:
            with open(path) as f:
                rec = json.load(f)
            tags, params, rid = rec["tags"], rec.get("params", {}), rec["run_id"]
        except (OSError, json.JSONDecodeError, KeyError, TypeError):
            continue  # a folder that is not right is verify's to name (import, report): export replaces it
        if tags.get(PROFILE_TAG):
            have_profiles.setdefault(tags[PROFILE_TAG], rid)
        if tags.get(KIND_TAG) == "teacher" and tags.get(CONFIG_HASH_TAG):
            have_hashes.setdefault(_setup(tags, params), (tags[CONFIG_HASH_TAG], rid))
    for run in runs:
        tags, rid = run.data.tags, exported_id(run)
        profile = tags.get(PROFILE_TAG)
        others = {p: r for p, r in have_profiles.items() if p != profile and r != rid}
        if profile and others:
            p, r = next(iter(others.items()))
            raise UserInputError(f"{out} holds runs of profile {p} (e.g. {r[:8]}); run {rid[:8]} is profile {profile}: "
                                 f"export it into a folder of its own (--out results/NAME)")
        have_profiles.setdefault(profile, rid)
        if tags.get(KIND_TAG) != "teacher" or not tags.get(CONFIG_HASH_TAG):
            continue
        key = _setup(tags, run.data.params)
        known = have_hashes.setdefault(key, (tags[CONFIG_HASH_TAG], rid))
        if known[0] != tags[CONFIG_HASH_TAG] and known[1] != rid:
            raise UserInputError(f"{out} holds {key[0]} teachers of setup {known[0]} (e.g. {known[1][:8]}); run "
                                 f"{rid[:8]} is setup {tags[CONFIG_HASH_TAG]} (another config): export it into a "
                                 f"folder of its own (--out results/NAME)")


def export_results(runs: list, out: str, logs_dirs: list[str] | None = None, video: bool = True,
                   video_steps: int | None = None) -> dict:
    """Write ``runs`` into the results folder ``out`` (module doc); return the manifest. ``video_steps``: the
    GIFs' length in policy steps (default ``lab.replay.video.GAIT_STEPS``). Refused in one line, before anything
    is written, when a run would mix profiles or setups in the folder (``check_one_setup``)."""
    from lab.replay.video import GAIT_STEPS

    video_steps = (video_steps or GAIT_STEPS) if video else 0
    check_one_setup(runs, out)
    c = tracking.client()
    logs_dirs = logs_dirs or [str(data_dir() / "logs")]
    os.makedirs(os.path.join(out, "runs"), exist_ok=True)
    for run in runs:
        rid = exported_id(run)
        final = os.path.join(out, "runs", rid)
        staging = tempfile.mkdtemp(prefix=f".{rid}-", dir=os.path.join(out, "runs"))
        try:
            with open(os.path.join(staging, "run.json"), "w") as f:
                json.dump(_run_json(c, run), f, indent=2, sort_keys=True)
            _metrics_frame(c, run).to_parquet(os.path.join(staging, "metrics.parquet"), index=False,
                                              compression="zstd")
            if run.data.tags.get(KIND_TAG) == "teacher":
                _teacher_files(run, staging, logs_dirs, video_steps)
            elif run.data.tags.get(KIND_TAG) == ADAPTATION_KIND:
                _adaptation_files(run, staging)
            else:
                _student_files(run, staging, logs_dirs, video_steps)
            if os.path.isdir(final):
                shutil.rmtree(final)
            os.replace(staging, final)
        finally:
            if os.path.isdir(staging):
                shutil.rmtree(staging)
    return write_manifest(out)


def superseded_students(out: str, teacher_id: str, keep_id: str) -> list[str]:
    """The exported ids of the students of teacher ``teacher_id`` (an exported id) in the results folder ``out``
    other than ``keep_id``: a study whose DAgger settings changed keeps one student per teacher."""
    found = []
    for path in sorted(glob.glob(os.path.join(out, "runs", "*", "run.json"))):
        with open(path) as f:
            record = json.load(f)
        tags = record.get("tags", {})
        if tags.get(KIND_TAG) == "student" and tags.get(TEACHER_TAG) == teacher_id and record["run_id"] != keep_id:
            found.append(record["run_id"])
    return found


def remove_runs(out: str, run_ids: list[str]) -> dict:
    """Delete runs' folders from the results folder ``out`` and rewrite its manifest; return the manifest."""
    for run_id in run_ids:
        shutil.rmtree(os.path.join(out, "runs", run_id))
    return write_manifest(out)
