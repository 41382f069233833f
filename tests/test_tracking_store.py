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
