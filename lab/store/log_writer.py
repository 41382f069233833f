"""rsl-rl's LogWriter for MLflow: a training's scalars, one ``log_batch`` an iteration.

Metrics are buffered per iteration and written with one ``log_batch`` call (BENCHMARKS.md, "MLflow logging
cost": ~5 ms a point with ``log_metric`` on sqlite, 0.18 s for 1000 points in a batch). Its own module so that
the store (tracking.py) is read without importing rsl-rl and torch.
"""

from __future__ import annotations

import time

from mlflow.entities import Metric
from mlflow.tracking import MlflowClient

from lab.store.tracking import client
from trainers.names import RSL_LOGGER_TAGS
from trainers.rsl_adapter import LogWriter


class MlflowLogWriter(LogWriter):
    """rsl-rl LogWriter: buffers an iteration's scalars, writes them in one log_batch when the step moves.

    rsl-rl's tags are renamed to the project's metric keys (``trainers.names.RSL_LOGGER_TAGS``); keys
    that already carry a project namespace (``episode_sum/...``) pass unchanged. Steps at or below
    ``skip_through`` are dropped: after a resume they were logged by the run that was killed.
    """

    def __init__(self, log_dir: str | None = None, run_id: str = "", skip_through: int = -1,
                 tracking_uri: str | None = None) -> None:
        self.client = MlflowClient(tracking_uri) if tracking_uri else client()
        self.run_id, self.skip_through = run_id, skip_through
        self._step: int | None = None
        self._buffer: dict[str, float] = {}
        self.last: dict[str, float] = {}  # the last flushed iteration's metrics, for progress lines

    @property
    def pending(self) -> dict[str, float]:
        """The current iteration's metrics, not yet flushed (they go out when the step moves or at a save)."""
        return self._buffer

    def add_scalar(self, tag: str, scalar_value: float, global_step: int) -> None:
        key = RSL_LOGGER_TAGS.get(tag, tag)
        if key is None:
            return
        if self._step is not None and global_step != self._step:
            self.flush()
        self._step = global_step
        self._buffer[key] = float(scalar_value)

    def flush(self) -> None:
        if self._step is None or not self._buffer:
            return
        step, buffer = self._step, self._buffer
        self._buffer = {}
        self.last = dict(buffer)
        if step <= self.skip_through:
            return
        now = int(time.time() * 1000)
        metrics = [Metric(k, v, now, step) for k, v in buffer.items()]
        for i in range(0, len(metrics), 1000):
            self.client.log_batch(self.run_id, metrics=metrics[i:i + 1000], synchronous=True)

    def save_model(self, model_path: str, it: int) -> None:
        """Checkpoints go to the run's artifacts under checkpoints/."""
        self.flush()
        self.client.log_artifact(self.run_id, model_path, "checkpoints")

    def save_file(self, path: str) -> None:
        """rsl-rl's code-state files (git diff of the checkout) go to artifacts under code/."""
        self.client.log_artifact(self.run_id, path, "code")

    def stop(self) -> None:
        self.flush()
