"""The embedded MLflow store: several first processes on a fresh data dir create it once, without a race."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_three_first_processes_on_a_fresh_data_dir_share_one_store_and_experiment(tmp_path):
    # without the creation lock two of three such processes died in MLflow's alembic migration (2 tries of 2)
    env = {**os.environ, "IDH_DATA_DIR": str(tmp_path / "data"), "MLFLOW_DISABLE_TELEMETRY": "true"}
    env.pop("MLFLOW_TRACKING_URI", None)
    code = "from lab.store import tracking; print(tracking.experiment_id('idh-first'))"
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(3)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], [err[-1500:] for _, err in outs]
    ids = {out.strip() for out, _ in outs}
    assert len(ids) == 1, ids  # one experiment, not one per process


def test_a_run_is_absent_only_when_mlflow_says_so_not_when_the_store_fails():
    from types import SimpleNamespace

    import pytest
    from mlflow.exceptions import MlflowException
    from mlflow.protos.databricks_pb2 import INTERNAL_ERROR, RESOURCE_DOES_NOT_EXIST

    from lab.store.run_record import present_run

    class Store:
        def __init__(self, error):
            self.error = error

        def get_run(self, run_id):
            raise self.error

        def search_experiments(self):
            return [SimpleNamespace(experiment_id="1")]

        def search_runs(self, ids, filter_string, max_results):
            assert "idh.source_run_id" in filter_string
            return [SimpleNamespace(info=SimpleNamespace(run_id="imported"))] if "known" in filter_string else []

    missing = MlflowException("Run with id=x not found", error_code=RESOURCE_DOES_NOT_EXIST)
    assert present_run(Store(missing), "known") == "imported"  # absent itself: the run a results import made of it
    assert present_run(Store(missing), "other") is None
    locked = MlflowException("(sqlite3.OperationalError) database is locked", error_code=INTERNAL_ERROR)
    with pytest.raises(MlflowException, match="database is locked"):  # not "not in this store"
        present_run(Store(locked), "known")


def test_a_run_records_its_commit_dirty_only_when_code_differs_not_results(tmp_path, monkeypatch):
    import subprocess

    from lab.store import run_record

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    (tmp_path / "lab").mkdir()
    (tmp_path / "results" / "study").mkdir(parents=True)
    (tmp_path / "lab" / "code.py").write_text("x = 1\n")
    (tmp_path / "results" / "study" / "manifest.json").write_text("{}\n")
    git("init", "-q")
    git("add", "-A")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "c")
    monkeypatch.setattr(run_record, "PROJECT_ROOT", tmp_path)
    head = run_record.git_sha()
    assert len(head) == 40
    (tmp_path / "results" / "study" / "manifest.json").write_text('{"runs": 1}\n')  # a study exporting as it runs
    assert run_record.git_sha() == head
    (tmp_path / "lab" / "code.py").write_text("x = 2\n")
    assert run_record.git_sha() == head + "+dirty"
