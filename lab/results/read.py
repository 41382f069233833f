"""A verified results folder's runs, and the folder as the reports' source (``ResultSet``, `lab report --from`)."""

from __future__ import annotations

import glob
import json
import os
from dataclasses import dataclass, field
from types import SimpleNamespace

import pandas as pd

from lab.results.verify import verify
from lab.store.run_record import ADAPTATION_KIND, CONFIG_TAG, KIND_TAG, SEED_TAG, STUDY_TAG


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
