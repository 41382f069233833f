"""Report benchmark: all tables and figures from 15 runs x 1000 iterations (+ 3 robot logs of 10,000 steps).

Builds a throw-away embedded MLflow store with 3 configurations x 5 seeds of synthetic metric
histories (every report metric at every iteration), then times `report_all` twice: the first call
fetches from MLflow and fills the history cache, the second reads the cache.
Run: `python benchmarks/bench_report.py` (prints one JSON line).
"""

from __future__ import annotations

import json
import os
import tempfile
import time

import numpy as np
import pandas as pd


def main() -> None:
    os.environ["IDH_DATA_DIR"] = tempfile.mkdtemp(prefix="idh-bench-report-")
    os.environ.pop("MLFLOW_TRACKING_URI", None)
    from mlflow.entities import Metric

    from lab.store import tracking
    from lab.store.paths import data_dir
    from lab.reporting.report import report_all
    from reports import robot_log as RL
    from trainers.names import DYNAMICS_TERM, REWARD_TERMS, episode_sum_key

    c = tracking.client()
    exp = tracking.experiment_id("idh-bench")
    keys = [episode_sum_key(t) for t in (*REWARD_TERMS, DYNAMICS_TERM)] + [
        "episode/length_s", "perf/env_steps_per_s", "perf/collection_s", "perf/learning_s", "loss/surrogate",
        "loss/value", "loss/entropy", "loss/dynamics"]
    rng = np.random.default_rng(0)
    t0 = time.time()
    for config in ("baseline", "no_aux", "with_aux"):
        for seed in range(5):
            run = c.create_run(exp, tags={"idh.kind": "teacher", "idh.config": config, "idh.seed": str(seed),
                                          "idh.git_sha": "bench", "idh.config_hash": "0" * 12, "idh.profile": "bench"})
            now = int(time.time() * 1000)
            points = [Metric(k, float(rng.normal()), now, step) for step in range(1000) for k in keys]
            for i in range(0, len(points), 1000):
                c.log_batch(run.info.run_id, metrics=points[i:i + 1000])
            c.set_terminated(run.info.run_id, "FINISHED")
    setup_s = time.time() - t0
    logs = data_dir() / "logs"
    for config in ("baseline", "no_aux", "with_aux"):
        n = 10000
        data = {"time": np.arange(n) / 50.0}
        for f in RL.JOINT_FIELDS:
            for col in RL.joint_columns(f):
                data[col] = rng.normal(size=n)
        for col in RL.COMMAND_COLUMNS:
            data[col] = np.zeros(n)
        RL.write(RL.RobotLog(RL.LogMeta(config, "", "sim", 50.0), pd.DataFrame(data)), str(logs / f"{config}.parquet"))
    out = data_dir() / "bundle"
    t0 = time.time()
    report_all(str(out), logs=[str(logs)], log_to_mlflow=False)
    first = time.time() - t0
    t0 = time.time()
    report_all(str(out), logs=[str(logs)], log_to_mlflow=False)
    cached = time.time() - t0
    print(json.dumps({"runs": 15, "iterations": 1000, "metrics_per_run": len(keys), "robot_logs": 3,
                      "log_steps": 10000, "setup_s": round(setup_s, 1), "report_all_uncached_s": round(first, 2),
                      "report_all_cached_s": round(cached, 2)}))


if __name__ == "__main__":
    main()
