"""Where a study lives, and how a dead worker's trial is told from a live one.

Storages (``--storage``):
- default: Optuna's journal file ``<data>/optuna/journal.log`` (or any ``*.log`` path), one machine. Every
  write is an append under an ``flock`` the kernel drops when its holder dies, so a trial is popped by
  exactly one worker and a ``kill -9`` never leaves a stale lock. (SQLite is refused: its ``FOR UPDATE``
  does not lock, and two workers were measured taking the same queued trial.)
- ``postgresql://...``: several machines, each running the same `lab sweep` command; Optuna heartbeats.

Liveness: every worker holds an exclusive ``flock`` on its own lease file for its whole life and writes
the lease's path, its host and the trial number into the trial it runs (user attr ``worker``). The
kernel frees the lease when the worker exits or is killed, so a RUNNING trial whose lease on this host
is free was orphaned: it is failed and re-queued at once, with no grace period. A trial run on another
host is left to the heartbeats (PostgreSQL); journal studies are one-host.
"""

from __future__ import annotations

import fcntl
import os
import socket
import uuid
from datetime import datetime
from pathlib import Path

from lab.store import tracking
from lab.store.paths import data_dir
from lab.store.run_record import FAILURE_TAG, STUDY_TAG, TRIAL_TAG
from trainers.errors import UserInputError

JOURNAL_SUFFIX = ".log"
# A journal trial popped this long ago and still without a worker lease lost its worker between the pop
# and run_trial's first write (a few ms apart in a live worker).
UNCLAIMED_S = 60.0


def default_storage_url() -> str:
    folder = data_dir() / "optuna"
    folder.mkdir(parents=True, exist_ok=True)
    return str(folder / "journal.log")


def is_journal(url: str) -> bool:
    return url.endswith(JOURNAL_SUFFIX) and "://" not in url


def open_storage(url: str | None, heartbeat_s: int = 60, grace_s: int = 180, max_retry: int = 3):
    """An Optuna storage for ``url`` (default: the journal file); UserInputError if it cannot be used."""
    import warnings

    import optuna

    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    optuna.logging.set_verbosity(optuna.logging.ERROR)  # a failed trial is one line of lab's, not Optuna's traceback
    url = url or default_storage_url()
    if url.startswith("sqlite:"):
        raise UserInputError(f"--storage {url}: SQLite cannot hand out trials to parallel workers exactly once "
                             f"(no row locks); use a journal file (PATH{JOURNAL_SUFFIX}, the default) or "
                             "postgresql://USER@HOST/DB")
    if is_journal(url):
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        path = Path(url)
        if not path.parent.is_dir():
            raise UserInputError(f"--storage {url}: folder {path.parent} does not exist")
        return JournalStorage(JournalFileBackend(str(path), lock_obj=tracking.FileLock(str(path) + ".lock")))
    if url.startswith("postgresql+psycopg2://"):
        raise UserInputError(f"--storage {tracking.redact(url)!r}: psycopg2 is not installed (the toolkit ships "
                             "psycopg 3); use postgresql://USER@HOST/DB or postgresql+psycopg://USER@HOST/DB")
    from urllib.parse import urlsplit

    try:
        urlsplit(url).port  # noqa: B018 - parses the port: "host:notaport" and "[::1" raise here
    except ValueError as exc:
        raise UserInputError(f"--storage {tracking.redact(url)!r} is not a valid URL ({exc}); use "
                             f"postgresql://USER@HOST[:PORT]/DB") from None
    if not url.startswith(("postgresql://", "postgresql+psycopg://")):
        raise UserInputError(f"--storage {tracking.redact(url)!r}: use a journal file PATH{JOURNAL_SUFFIX} (one "
                             "machine) or postgresql://USER@HOST/DB")
    from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback

    try:
        return RDBStorage(url, heartbeat_interval=heartbeat_s, grace_period=grace_s,
                          heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=max_retry),
                          engine_kwargs={"pool_pre_ping": True})
    except Exception as exc:  # noqa: BLE001 - sqlalchemy/driver errors of many kinds
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserInputError(f"cannot open study storage {tracking.redact(url)}: "
                             f"{tracking.redact_text(first, url)[:200]}") from None


# ----------------------------------------------------------------------------------------- leases
class WorkerLease:
    """An exclusive lock a worker holds for its life: free means the worker is gone."""

    def __init__(self) -> None:
        folder = data_dir() / "optuna" / "leases"
        folder.mkdir(parents=True, exist_ok=True)
        self.host = socket.gethostname()
        self.path = str(folder / f"{self.host}-{os.getpid()}-{uuid.uuid4().hex[:8]}.lock")
        self._fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
        fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)

    def claim(self, trial) -> None:
        """Mark ``trial`` (an optuna Trial) as run by this worker."""
        trial.set_user_attr("worker", {"host": self.host, "lease": self.path, "trial": trial.number})


def lease_is_held(path: str) -> bool:
    """Whether a live process holds the lease at ``path`` (a missing file is a worker long gone)."""
    try:
        fd = os.open(path, os.O_RDWR)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def orphaned(trial, journal: bool, now: datetime | None = None) -> bool:
    """Whether a RUNNING ``trial`` (FrozenTrial) has lost its worker, as far as this host can tell."""
    w = trial.user_attrs.get("worker")
    if isinstance(w, dict) and w.get("trial") == trial.number:  # a retry inherits its original's attr: ignored
        return w.get("host") == socket.gethostname() and not lease_is_held(w["lease"])
    if not journal or trial.datetime_start is None:
        return False  # PostgreSQL: the heartbeats decide
    start = trial.datetime_start  # the journal stores it with its zone
    now = now or datetime.now(start.tzinfo)
    return (now - start).total_seconds() > UNCLAIMED_S


def reap_orphans(study, journal: bool, max_retry: int) -> list[int]:
    """Fail every orphaned RUNNING trial and queue its retry (same params); return their numbers."""
    import warnings

    from optuna.exceptions import ExperimentalWarning
    from optuna.storages import RetryHeartbeatStaleTrialCallback
    from optuna.trial import TrialState

    with warnings.catch_warnings():  # "experimental since v2.8.0": the replacement of the deprecated RetryFailedTrialCallback
        warnings.simplefilter("ignore", ExperimentalWarning)
        retry = RetryHeartbeatStaleTrialCallback(max_retry=max_retry)
    reaped = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if orphaned(t, journal):
            study.tell(t.number, state=TrialState.FAIL)
            retry(study, study.get_trials(deepcopy=False)[t.number])
            reaped.append(t.number)
    return reaped


def close_orphan_runs(study, study_name: str, experiment: str) -> int:
    """End as KILLED every RUNNING MLflow run of the study whose trial is no longer RUNNING; return how many."""
    from optuna.trial import TrialState

    c = tracking.client()
    exp = c.get_experiment_by_name(experiment)
    if exp is None:
        return 0
    running = {str(t.number) for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))}
    runs = c.search_runs([exp.experiment_id], f"tags.`{STUDY_TAG}` = '{study_name}' and attributes.status = 'RUNNING'",
                         max_results=10000)
    closed = 0
    for r in runs:
        trial = r.data.tags.get(TRIAL_TAG)
        if trial is not None and trial not in running:
            c.set_tag(r.info.run_id, FAILURE_TAG, f"its sweep worker died; trial {trial} was re-queued")
            c.set_terminated(r.info.run_id, "KILLED")
            closed += 1
    return closed


def die_with_parent(parent_pid: int) -> None:
    """End this process when ``parent_pid`` (the sweep parent) dies, even by SIGKILL."""
    import signal
    import sys
    import threading
    import time

    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def watch() -> None:  # other platforms (and belt and braces): poll the parent
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="die-with-parent").start()
