"""Pretrained policies shipped with the package: `--pretrained NAME [--student]` on replay, eval and walk-check.

Each shipped policy is a results folder (lab/results/) under ``lab/pretrained/<NAME>/``: one teacher
run and, when distilled, its student and the teacher's stored adaptation (``lab adapt``, which `lab distill` loads),
with the resolved config, the commit (tag ``idh.git_sha``), the config hash, the command that made it
(``COMMAND.txt``) and its walk-check summary (``walk.json``). Using one imports
it into the current MLflow store the first time (``import_results``: checked against its manifest, then
idempotent), so every command that takes ``--run`` works on it with no training. ``--student`` gives the
student's exported ``policy.onnx`` instead, for the commands that take ``--policy``.
"""

from __future__ import annotations

import os
from importlib import resources

from lab.results.export import write_manifest

from lab.results.importer import import_results

from lab.results.read import read_runs
from trainers.errors import UserInputError

COMMAND = "COMMAND.txt"  # how a shipped policy was made, listed in its manifest beside its runs


def pretrained_root() -> str:
    """The folder of shipped policies (package data; ``$IDH_PRETRAINED_DIR`` overrides it, for tests)."""
    return os.environ.get("IDH_PRETRAINED_DIR") or str(resources.files("lab").joinpath("pretrained"))


def available() -> list[str]:
    root = pretrained_root()
    return sorted(n for n in os.listdir(root) if os.path.isfile(os.path.join(root, n, "manifest.json"))) \
        if os.path.isdir(root) else []


def seal(folder: str) -> dict:
    """Rewrite a shipped policy's manifest over its runs and its COMMAND.txt, after either was edited (a new
    export into it, a command written out against changed defaults); return the manifest."""
    if not os.path.isfile(os.path.join(folder, COMMAND)):
        raise UserInputError(f"{folder}: no {COMMAND}; a shipped policy says how it was made (lab/store/pretrained.py)")
    return write_manifest(folder, beside=(COMMAND,))


def pretrained(name: str, student: bool = False) -> str:
    """The store's run id of shipped policy ``name`` (imported on first use), or with ``student`` the path of
    its student's policy.onnx; UserInputError with one line for an unknown name or a missing student."""
    names = available()
    if name not in names:
        shipped = ", ".join(names) if names else "none are shipped in this checkout"
        raise UserInputError(f"--pretrained {name!r}: no such shipped policy ({shipped})")
    folder = os.path.join(pretrained_root(), name)
    runs = read_runs(folder)
    students = [r for r in runs if r.kind == "student"]
    if student and not students:
        raise UserInputError(f"--pretrained {name} --student: no student is shipped with it")
    imported = dict((source, store_id) for source, store_id, _ in import_results(folder))  # its teacher, too
    if student:
        return os.path.join(students[0].folder, "student", "policy.onnx")
    return next(imported[r.run_id] for r in runs if r.kind == "teacher")
