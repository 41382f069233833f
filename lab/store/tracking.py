"""MLflow: the tracking URI, experiments with their artifact folders (rsl-rl's LogWriter for MLflow: log_writer.py).

URI: ``MLFLOW_TRACKING_URI`` when set (e.g. a shared `mlflow server`), else an embedded sqlite store
``<data>/mlflow/mlflow.db`` with artifacts in ``<data>/mlflow/artifacts`` -- never the process's cwd.
"""

from __future__ import annotations

import fcntl
import logging
import os
from urllib.parse import parse_qsl, unquote, urlencode, urlsplit, urlunsplit

from lab.store.paths import data_dir

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")  # a bar per download would bury the output

from mlflow.entities import Metric  # noqa: E402,F401  (re-exported: log_batch callers build Metric rows)
from mlflow.tracking import MlflowClient  # noqa: E402

for _name in ("mlflow", "alembic"):  # store creation/migration chatter on stderr (set after mlflow's import)
    logging.getLogger(_name).setLevel(logging.WARNING)


def embedded_uri() -> str:
    """The embedded store: sqlite under the data dir."""
    folder = data_dir() / "mlflow"
    folder.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{folder / 'mlflow.db'}"


def tracking_uri() -> str:
    """The MLflow tracking URI this process uses: ``MLFLOW_TRACKING_URI`` if set, else the embedded store."""
    return os.environ.get("MLFLOW_TRACKING_URI") or embedded_uri()


SECRET_QUERY_KEYS = ("password", "passwd", "pwd", "pass", "secret", "token", "key", "sslpassword", "api_key")


def _secret_values(uri: str) -> list[str]:
    """The password of the userinfo and the values of secret-looking query keys, raw and URL-decoded."""
    try:
        parts = urlsplit(uri)
    except ValueError:  # not a URL at all (e.g. "postgresql://[::1/db"): ``redact`` masks the whole userinfo
        return [uri]
    values = []
    userinfo = parts.netloc.rpartition("@")[0]
    if ":" in userinfo:
        values.append(userinfo.split(":", 1)[1])
    values += [v for k, v in parse_qsl(parts.query, keep_blank_values=True) if k.lower() in SECRET_QUERY_KEYS]
    out = {x for v in values if v for x in (v, unquote(v))}
    return sorted(out, key=len, reverse=True)


def redact(uri: str) -> str:
    """The URI with its password (userinfo, or a password/secret/token query key) replaced by ***."""
    if not _secret_values(uri):
        return uri
    try:
        parts = urlsplit(uri)
    except ValueError:
        import re

        return re.sub(r"://[^/]*@", "://***@", uri)
    user, sep, host = parts.netloc.rpartition("@")
    if sep and ":" in user:
        user = user.split(":", 1)[0] + ":***"
    netloc = f"{user}@{host}" if sep else parts.netloc
    query = parts.query
    if query:
        pairs = parse_qsl(query, keep_blank_values=True)
        query = urlencode([(k, "***" if k.lower() in SECRET_QUERY_KEYS else v) for k, v in pairs], safe="*")
    return urlunsplit(parts._replace(netloc=netloc, query=query))


def redact_text(text: str, uri: str) -> str:
    """``text`` (a driver's error message) with every secret of ``uri`` and the URI itself redacted."""
    text = text.replace(uri, redact(uri))
    for secret in _secret_values(uri):
        text = text.replace(secret, "***")
        # a driver that splits 'user:p@ss@host' at the first '@' names the host 'ss@host': hide such tails
        for tail in secret.split("@")[1:]:
            if tail:
                text = text.replace(tail + "@", "***@")
    return text


_READY: set[str] = set()  # embedded stores this process has seen created


class FileLock:
    """An exclusive ``fcntl.flock`` on ``path`` (acquire / release, or ``with``): released by the kernel when
    its holder dies, so a kill never leaves it stale. Also Optuna's journal-file lock object."""

    def __init__(self, path: str) -> None:
        self.path, self._fd = str(path), None

    def acquire(self) -> bool:
        os.makedirs(os.path.dirname(self.path) or ".", exist_ok=True)
        self._fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
        fcntl.flock(self._fd, fcntl.LOCK_EX)
        return True

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)  # closing drops the lock

    def __enter__(self) -> FileLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _store_lock() -> FileLock:
    """One process at a time creates the embedded store: ``<data>/mlflow/.create.lock``."""
    return FileLock(str(data_dir() / "mlflow" / ".create.lock"))


def _ensure_store(uri: str) -> None:
    """Create (migrate) the embedded store under the lock: processes racing in MLflow's alembic migration of
    a fresh file fail ("expected to match one row ... in 'alembic_version'")."""
    if uri in _READY:
        return
    with _store_lock():
        MlflowClient(uri).search_experiments(max_results=1)
    _READY.add(uri)


_REACHED: set[str] = set()  # tracking servers this process has reached
CONNECT_TIMEOUT_S = 5.0  # a server that does not accept a connection in this long is named, not retried for minutes


def _check_server(uri: str) -> None:
    """One line when an http(s) ``MLFLOW_TRACKING_URI`` is malformed or accepts no connection (MLflow itself
    retries for ~2 minutes and then prints its traceback)."""
    import socket

    from trainers.errors import UserInputError

    if uri in _REACHED or not uri.startswith(("http://", "https://")):
        return
    try:
        parts = urlsplit(uri)
        host, port = parts.hostname, parts.port or (443 if parts.scheme == "https" else 80)
    except ValueError as exc:
        raise UserInputError(f"MLFLOW_TRACKING_URI {redact(uri)!r} is not a URL ({exc}); fix it, or unset it for "
                             f"the embedded store under the data dir") from None
    if not host:
        raise UserInputError(f"MLFLOW_TRACKING_URI {redact(uri)!r} names no host; fix it, or unset it")
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise UserInputError(f"MLFLOW_TRACKING_URI {redact(uri)}: no tracking server answers at {host}:{port} "
                             f"({exc.strerror or type(exc).__name__}); start it (`mlflow server --host 127.0.0.1`) or "
                             f"unset MLFLOW_TRACKING_URI for the embedded store") from None
    _REACHED.add(uri)


def client() -> MlflowClient:
    """A client on ``tracking_uri()`` (the URI is passed explicitly; the process's MLflow globals are untouched)."""
    uri = tracking_uri()
    if uri == embedded_uri():
        _ensure_store(uri)
    else:
        _check_server(uri)
    return MlflowClient(uri)


def get_run(run_id: str):
    """The MLflow run ``run_id``; UserInputError with one line if the store has none such."""
    from trainers.errors import UserInputError

    try:
        return client().get_run(run_id)
    except Exception:  # noqa: BLE001 - mlflow raises MlflowException/RestException variants for a bad id
        raise UserInputError(f"no MLflow run {run_id!r} at {redact(tracking_uri())}; `lab runs` lists the runs") from None


def experiment_id(name: str) -> str:
    """Id of experiment ``name``, created with an artifact folder under the data dir if it is new."""
    c = client()
    exp = c.get_experiment_by_name(name)
    if exp is not None:
        return exp.experiment_id
    if tracking_uri() != embedded_uri():  # a shared server decides its own artifact store
        try:
            return c.create_experiment(name)
        except Exception:  # noqa: BLE001 - another process created it first (RESOURCE_ALREADY_EXISTS)
            exp = c.get_experiment_by_name(name)
            if exp is None:
                raise
            return exp.experiment_id
    with _store_lock():  # two first trainings at once must not both create it
        exp = c.get_experiment_by_name(name)
        if exp is not None:
            return exp.experiment_id
        return c.create_experiment(name, artifact_location=(data_dir() / "mlflow" / "artifacts" / name).as_uri())
