"""Runs an import of a results folder left half-made: created in the store, never published.

`lab results import` tags each run it writes with its process (``IMPORTING_TAG``, "pid@host") until every run of
the folder is whole, then removes the tag (lab/results/importer.py). A run so tagged by a process that no longer
runs, or (a toolkit before the tag) made by an import and still RUNNING, is half-made: `lab runs` names it, and the
next import deletes and remakes it.
"""

from __future__ import annotations

import os

from lab.store.run_record import SOURCE_RUN_ID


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
