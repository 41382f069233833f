"""`lab bench learn`'s measurement on a run with hand-made metric histories."""

from __future__ import annotations

import time

import pytest
from mlflow.entities import Metric, Param

from lab.store import tracking
from lab.tools.bench_learn import time_to_tracking


def test_time_to_tracking_from_metric_history(tmp_path, monkeypatch):
    monkeypatch.setenv("IDH_DATA_DIR", str(tmp_path))
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    c = tracking.client()
    run_id = c.create_run(tracking.experiment_id("bench"), tags={"idh.config": "with_aux"}).info.run_id
    c.log_batch(run_id, params=[Param("env.num_envs", "100"), Param("ppo.num_steps_per_env", "24")])
    now = int(time.time() * 1000)
    # episodes of 10 s: max tracking sum 1.0 * 10 = 10; fractions 0.5, 0.7, 0.85, 0.9
    sums, lengths = [5.0, 7.0, 8.5, 9.0], [10.0] * 4
    metrics = []
    for it in range(4):
        metrics += [Metric("episode_sum/tracking_lin_vel", sums[it], now, it),
                    Metric("episode/length_s", lengths[it], now, it),
                    Metric("perf/collection_s", 2.0, now, it), Metric("perf/learning_s", 1.0, now, it)]
    metrics.append(Metric("gait/trots", 1.0, now, 3))
    c.log_batch(run_id, metrics=metrics)
    r = time_to_tracking(run_id, 0.8)
    assert r["reached"] == {"iteration": 3, "wall_s": 9.0, "env_steps": 3 * 2400}
    assert r["best_tracking_fraction"] == pytest.approx(0.9)
    assert r["update_share"] == pytest.approx(1 / 3, abs=1e-3) and r["trots"] is True
    assert r["walks"] is True
    assert time_to_tracking(run_id, 0.95)["reached"] is None and time_to_tracking(run_id, 0.95)["walks"] is False
    c.log_batch(run_id, metrics=[Metric("gait/trots", 0.0, now, 4)])  # a skating end-of-run gait: no walk
    assert time_to_tracking(run_id, 0.8)["walks"] is False


def test_tracking_fraction_divides_by_the_runs_own_weight(tmp_path, monkeypatch):
    monkeypatch.setenv("IDH_DATA_DIR", str(tmp_path))
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    c = tracking.client()
    run_id = c.create_run(tracking.experiment_id("bench"), tags={"idh.config": "baseline"}).info.run_id
    c.log_batch(run_id, params=[Param("env.num_envs", "100"), Param("ppo.num_steps_per_env", "24"),
                                Param("env.rewards.weights.tracking_lin_vel", "2.0")])
    now = int(time.time() * 1000)
    # weight 2, episodes of 10 s: max sum 20; sums 10, 14, 17, 18 are fractions 0.5, 0.7, 0.85, 0.9
    # (at the paper's weight 1 they would read 1.0 and more: reached at the first); iterations count from 1
    metrics = []
    for it, total in enumerate([10.0, 14.0, 17.0, 18.0]):
        metrics += [Metric("episode_sum/tracking_lin_vel", total, now, it), Metric("episode/length_s", 10.0, now, it),
                    Metric("perf/collection_s", 2.0, now, it), Metric("perf/learning_s", 1.0, now, it)]
    c.log_batch(run_id, metrics=metrics)
    r = time_to_tracking(run_id, 0.8)
    assert r["reached"]["iteration"] == 3 and r["best_tracking_fraction"] == pytest.approx(0.9)
