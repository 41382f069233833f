"""SIGTERM as an exception while a long job runs, so its MLflow run ends KILLED instead of RUNNING."""
from __future__ import annotations

import contextlib
import signal
import threading


@contextlib.contextmanager
def sigterm_raises():
    """While inside, SIGTERM (`kill PID`, a batch scheduler's stop) raises SystemExit(128 + 15 = 143), so the
    job's ``except BaseException`` marks its run KILLED; the previous handler comes back afterwards. Outside
    the main thread (where signals never arrive) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
