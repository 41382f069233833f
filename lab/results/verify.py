"""A results folder checked whole before anything reads it (module doc of lab/results/__init__.py)."""

from __future__ import annotations

import glob
import json
import os

from lab.store.run_record import ADAPTATION_KIND, ADAPTED_TEACHER, KIND_TAG
from trainers.atomic import file_sha256
from trainers.errors import UserInputError
from trainers.ppo.runner import load_weights

FORMAT = "idh-results/1"
MANIFEST = "manifest.json"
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
