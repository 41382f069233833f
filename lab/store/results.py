"""`lab results export / import`: runs as plain files that outlive the machine, and back into an MLflow store.

A results folder (``results/NAME/``):
- ``runs/<run_id>/run.json``: the run's experiment, name, status, times, tags and params;
- ``runs/<run_id>/metrics.parquet``: every metric with every step (key, step, value, timestamp ms);
- a teacher: ``config/resolved.json`` and ``config/versions.json`` (config, seed, git SHA in the tags, package
  versions), ``policy.pt`` (the selected checkpoint's actor, observation normalizer included, without
  critic or optimizer: a ``weights_only`` load), ``walk.json`` (its end-of-run walk-check and selection) and
  ``logs/*.parquet``, the robot logs ``lab eval`` wrote for it (found by the run id in their metadata);
- an adaptation (lab/training/stored_adaptation.py): ``adaptation/adapted_teacher.pt``;
- a student: ``student/encoder.pt``, its export ``student/policy.onnx`` + ``student/policy.json`` and the robot
  logs ``lab eval --policy`` wrote for it (``logs/*.parquet``, the same way);
- with ``video`` (the default): ``gait.gif`` (a teacher) or ``student/gait.gif``, the policy on the paper's
  protocol for 10 s (``lab.replay.video.gait_gif``), which ``lab report --all --from`` shows;
- ``manifest.json``: every file with its sha256 and size. Exporting into an existing folder adds or replaces
  run folders and rewrites the manifest over all of them; a run folder is written beside its place and moved
  in only when complete.
A run keeps one id in every results folder and on every machine (``exported_id``): the id it was first exported
under, which `lab results import` records on the run it makes (tag ``idh.source_run_id``). An export writes the
folder, ``run.json``'s id, a student's teacher tag, its ``policy.json`` run ids and the run id in each of its
robot logs' metadata under those ids, so a run imported on a new machine and exported again (e.g. with the robot
logs made there) replaces its own folder rather than adding a second copy under a new name.
``import_results`` checks every file against the manifest (and loads every tensor file ``weights_only``)
before it writes anything, then creates each run not yet in the store (new MLflow ids; the exported id in
the tag ``idh.source_run_id``; a student's teacher tags point at the imported teacher) with its params, tags,
metric histories, status, a teacher's working folder holding resolved.json and the policy as its selected
checkpoint, and copies every run's robot logs into the data folder. ``ResultSet`` reads a folder for
``lab report --from``: no MLflow store involved.
"""

from __future__ import annotations

import glob
import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from types import SimpleNamespace

import pandas as pd
import torch

from lab.store import tracking
from lab.store.paths import data_dir, runs_dir
from lab.store.run_record import (
    ADAPTATION_KIND, ADAPTATION_RUN_TAG, ADAPTED_TEACHER, CONFIG_HASH_TAG, CONFIG_TAG, KIND_TAG, LOCAL_DIR_TAG,
    PROFILE_TAG, SEED_TAG, SELECTED_BY, SELECTED_CHECKPOINT, SELECTED_ITERATION, SOURCE_RUN_ID, STUDY_TAG, TEACHER_TAG,
    WALKS, load_run_config, present_run, run_or_none,
)
from trainers.atomic import atomic_path, file_sha256
from trainers.errors import UserInputError
from trainers.ppo.runner import load_weights

FORMAT = "idh-results/1"
MANIFEST = "manifest.json"
POLICY_FORMAT = "idh-policy/1"


# ----------------------------------------------------------------------------------------------- export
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


def exported_id(run) -> str:
    """The id ``run`` (an MLflow run) has in results folders: the one it was imported from (tag
    ``idh.source_run_id``), else its own (module doc)."""
    return run.data.tags.get(SOURCE_RUN_ID, run.info.run_id)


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


# ----------------------------------------------------------------------------------------------- verify
RUN_KEYS = {"run_id": str, "experiment": str, "run_name": str, "status": str, "start_time": int, "end_time": int,
            "tags": dict, "params": dict}  # run.json's keys and their types (an import reads each)
KIND_FILES = {"teacher": ("config/resolved.json", "config/versions.json", "policy.pt"),  # what an import reads
              ADAPTATION_KIND: (ADAPTED_TEACHER,), "student": ("student/encoder.pt",)}
RUN_STATUSES = ("FINISHED", "FAILED", "KILLED")  # a run exported while RUNNING would be imported as never ending


def _manifest_entries(manifest: dict, path: str) -> list[dict]:
    """The manifest's file entries, each with a relative path, a sha256 and a size; one line for the first that
    lacks one."""
    files = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(files, list):
        raise UserInputError(f"{path} is not a results manifest (no file list)")
    for i, entry in enumerate(files):
        if not isinstance(entry, dict) or not isinstance(entry.get("file"), str):
            raise UserInputError(f"{path}: file entry {i} has no file name; re-export the folder")
        for key, kind in (("sha256", str), ("bytes", int)):
            if not isinstance(entry.get(key), kind) or isinstance(entry.get(key), bool):
                raise UserInputError(f"{path}: the entry of {entry['file']} has no {key}; re-export the folder "
                                     f"(`lab results export`) or restore its manifest")
    return files


def _unlisted(folder: str, listed: set[str]) -> list[str]:
    """Files under ``runs/`` (what an import and a report read) that the manifest does not list; not the staging
    folders of an export in progress (``runs/.ID-*``)."""
    out = []
    for root, dirs, names in os.walk(os.path.join(folder, "runs")):
        dirs[:] = [d for d in dirs if not d.startswith(".")]
        out += [rel for rel in (os.path.relpath(os.path.join(root, n), folder) for n in names) if rel not in listed]
    return sorted(out)


def _check_run_record(folder: str, run_dir: str, listed: set[str], importable: bool) -> None:
    """run.json's keys and types and, ``importable``, the files an import of its kind reads listed (a report reads
    none of the weights): one line for the first that is not right."""
    rel = os.path.relpath(run_dir, folder)
    path = os.path.join(run_dir, "run.json")
    if f"{rel}/run.json" not in listed:
        raise UserInputError(f"{rel} has no run.json in the manifest; re-export the run or remove its folder")
    try:
        with open(path) as f:
            record = json.load(f)
    except (OSError, json.JSONDecodeError) as exc:
        raise UserInputError(f"{path} is not readable JSON ({str(exc)[:80]}); re-export the run") from None
    for key, kind in RUN_KEYS.items():
        if not isinstance(record.get(key), kind) or isinstance(record.get(key), bool):
            raise UserInputError(f"{path} has no {key} ({kind.__name__}); re-export the run (`lab results export`)")
    if record["run_id"] != os.path.basename(run_dir):
        raise UserInputError(f"{path} names run {record['run_id']!r}, its folder another; re-export the run")
    if record["status"] not in RUN_STATUSES:
        raise UserInputError(f"{path}: status {record['status']!r}; a results folder holds ended runs "
                             f"({', '.join(RUN_STATUSES)})")
    kind = record["tags"].get(KIND_TAG)
    if kind not in KIND_FILES:
        raise UserInputError(f"{path}: kind {kind!r} is not one of {', '.join(KIND_FILES)}; re-export the run")
    for need in ("metrics.parquet", *(KIND_FILES[kind] if importable else ())):
        if f"{rel}/{need}" not in listed:
            raise UserInputError(f"{rel}/{need} is not in the manifest, and a {kind} needs it; re-export the run")


def verify(folder: str, importable: bool = False) -> dict:
    """The manifest of a results folder after checking it whole: every file it lists (present, size, sha256;
    tensors ``weights_only``, Parquet readable), no file under ``runs/`` it does not list, each run's run.json and,
    ``importable``, the files an import of its kind reads. UserInputError with one line naming the first thing
    that is not right."""
    path = os.path.join(folder, MANIFEST)
    if not os.path.isfile(path):
        raise UserInputError(f"{folder!r} has no {MANIFEST}; export one with `lab results export ... --out {folder}`")
    try:
        with open(path) as f:
            manifest = json.load(f)
    except (OSError, json.JSONDecodeError):
        raise UserInputError(f"{path} is not a results manifest (unreadable JSON)") from None
    files = _manifest_entries(manifest, path)
    if manifest.get("format") != FORMAT:
        raise UserInputError(f"{path}: format {manifest.get('format')!r}, this toolkit reads {FORMAT!r}")
    for entry in files:
        rel = entry["file"]
        full = os.path.normpath(os.path.join(folder, rel))
        if os.path.isabs(rel) or ".." in rel.split("/"):
            raise UserInputError(f"{path} lists {rel!r}, a path outside the results folder; refusing it")
        if not os.path.isfile(full):
            raise UserInputError(f"{full} is listed in {MANIFEST} but missing; re-export or restore it")
        if os.path.getsize(full) != entry["bytes"] or file_sha256(full) != entry["sha256"]:
            raise UserInputError(f"{full} does not match its sha256 in {MANIFEST} (corrupt or changed); "
                                 f"re-export it")
        if full.endswith(".pt"):
            load_weights(full, "results file", "`lab results export`")
        if full.endswith(".parquet"):
            import pyarrow.parquet as pq

            try:
                pq.read_metadata(full)
            except Exception as exc:  # noqa: BLE001 - pyarrow's errors for a torn file vary
                raise UserInputError(f"{full} is not a readable Parquet file ({str(exc)[:100]})") from None
    listed = {entry["file"] for entry in files}
    extra = _unlisted(folder, listed)
    if extra:
        raise UserInputError(f"{os.path.join(folder, extra[0])} is not in {MANIFEST} ({len(extra)} such file(s)): "
                             f"nothing unchecked is read; remove it, or re-export the run to list it")
    for run_dir in sorted(glob.glob(os.path.join(folder, "runs", "*"))):
        if os.path.isdir(run_dir) and not os.path.basename(run_dir).startswith("."):
            _check_run_record(folder, run_dir, listed, importable)
    return manifest


# ----------------------------------------------------------------------------------------------- read
@dataclass
class ExportedRun:
    folder: str
    record: dict
    metrics: pd.DataFrame = field(repr=False)

    @property
    def run_id(self) -> str:
        return self.record["run_id"]

    @property
    def kind(self) -> str:
        return self.record["tags"].get(KIND_TAG, "?")

    def as_mlflow_run(self) -> SimpleNamespace:
        """An object shaped like an MLflow Run (info / data with tags, params and latest metrics) for reports."""
        latest = (self.metrics.sort_values(["step", "timestamp"]).groupby("key")["value"].last().to_dict()
                  if len(self.metrics) else {})
        info = SimpleNamespace(run_id=self.run_id, status=self.record["status"], run_name=self.record["run_name"],
                               start_time=self.record["start_time"], end_time=self.record["end_time"])
        return SimpleNamespace(info=info, data=SimpleNamespace(tags=self.record["tags"], params=self.record["params"],
                                                                metrics=latest))


def read_runs(folder: str, importable: bool = False) -> list[ExportedRun]:
    """Every run of a verified results folder (teachers first); ``importable``: as ``verify``."""
    verify(folder, importable)
    return _read_run_folders(folder)


def _read_run_folders(folder: str) -> list[ExportedRun]:
    """The runs of ``folder`` (teachers first), read without checking them: ``verify`` has."""
    out = []
    for run_dir in sorted(glob.glob(os.path.join(folder, "runs", "*"))):
        if os.path.basename(run_dir).startswith("."):
            continue
        with open(os.path.join(run_dir, "run.json")) as f:
            record = json.load(f)
        out.append(ExportedRun(run_dir, record, pd.read_parquet(os.path.join(run_dir, "metrics.parquet"))))
    order = {"teacher": 0, ADAPTATION_KIND: 1}  # each run after those it links to (an import maps the links)
    return sorted(out, key=lambda r: (order.get(r.kind, 2), r.run_id))


class ResultSet:
    """A results folder as the reports' source (``lab report --from``): finished teachers, their metric
    histories and the robot logs exported with them."""

    def __init__(self, folder: str):
        self.folder = folder
        self.manifest = verify(folder)
        self.runs = _read_run_folders(folder)  # verified just above: each file hashed once

    def size(self) -> tuple[int, int, int]:
        """(runs, files, bytes) of the folder, from its verified manifest."""
        return len(self.manifest["runs"]), len(self.manifest["files"]), int(self.manifest["bytes"])

    def select(self, run_ids=None, study: str | None = None) -> list:
        chosen = [r for r in self.runs if r.kind == "teacher" and r.record["status"] == "FINISHED"
                  and (not run_ids or r.run_id in run_ids) and (study is None or r.record["tags"].get(STUDY_TAG) == study)]
        return [r.as_mlflow_run() for r in chosen]

    def students(self) -> list:
        """The folder's finished students, shaped like MLflow runs."""
        return [r.as_mlflow_run() for r in self.runs if r.kind == "student" and r.record["status"] == "FINISHED"]

    def histories(self, runs: list) -> pd.DataFrame:
        from lab.reporting.report_data import REPORT_METRIC_PREFIXES

        by_id = {r.run_id: r for r in self.runs}
        frames = []
        for run in runs:
            m = by_id[run.info.run_id].metrics
            f = m[m["key"].str.startswith(REPORT_METRIC_PREFIXES)][["key", "step", "value"]].rename(columns={"key": "metric"})
            f.insert(0, "seed", int(run.data.tags.get(SEED_TAG, -1)))
            f.insert(0, "config", run.data.tags.get(CONFIG_TAG, "?"))
            f.insert(0, "run_id", run.info.run_id)
            frames.append(f)
        cols = ["run_id", "config", "seed", "metric", "step", "value"]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=cols)

    def log_files(self) -> list[str]:
        return sorted(glob.glob(os.path.join(self.folder, "runs", "*", "logs", "*.parquet")))


# ----------------------------------------------------------------------------------------------- import
IMPORTING_TAG = "idh.importing"  # "pid@host" on a run while `lab results import` writes it; gone when it is whole


def _owner() -> str:
    import socket

    return f"{os.getpid()}@{socket.gethostname()}"


def _owner_alive(owner: str) -> bool | None:
    """Whether the import process ``owner`` ("pid@host") still runs: None where it cannot be told (another host)."""
    import socket

    pid, _, host = owner.partition("@")
    if host != socket.gethostname() or not pid.isdigit():
        return None
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def half_imports(c) -> list:
    """Runs an import left unfinished: tagged ``IMPORTING_TAG`` by a process that no longer runs, or (an older
    toolkit, which wrote no owner) made by an import (``idh.source_run_id``) and still RUNNING."""
    ids = [e.experiment_id for e in c.search_experiments()]
    if not ids:
        return []
    found = c.search_runs(ids, filter_string=f"tags.`{SOURCE_RUN_ID}` != ''", max_results=50000)
    return [r for r in found if (IMPORTING_TAG in r.data.tags and _owner_alive(r.data.tags[IMPORTING_TAG]) is False)
            or (IMPORTING_TAG not in r.data.tags and r.info.status == "RUNNING")]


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
