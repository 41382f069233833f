"""benchmarks/falls_breakdown.py: who fell, when, and how their draws differ from the rest."""

from __future__ import annotations

import numpy as np
import pytest


def test_fallers_their_times_and_the_correlation_of_a_draw_with_falling(benchmark_script):
    fb = benchmark_script("falls_breakdown")
    out = {"fell_at": np.array([3, -1, -1, 0]), "dt": 0.02, "command": np.array([[0.6, 0, 0]] * 4),
           "draws": {"friction": np.array([0.5, 1.0, 2.0, 3.0])}}
    s = fb.summarize(out)
    assert (s["robots"], s["fell"]) == (4, 2)
    assert s["fall_times_s"] == [0.0, 0.06]  # steps 0 and 3 at 50 Hz
    d = s["draws"]["friction"]
    assert (d["fell_mean"], d["rest_mean"]) == (1.75, 1.5)
    # by hand: x mean 1.625, y = (1, 0, 0, 1); cov 0.0625, sd_x sqrt(0.921875), sd_y 0.5
    assert d["r"] == pytest.approx(0.0625 / (np.sqrt(0.921875) * 0.5))


def test_a_rollout_on_a_smoke_teacher_has_the_verdicts_robots(benchmark_script, smoke_teacher, monkeypatch):
    from lab.evaluation.evaluate import PROTOCOL
    from lab.evaluation.policies import checkpoint_path
    from lab.store.run_record import load_run_config
    from lab.evaluation.walk_check import env_for_check

    fb = benchmark_script("falls_breakdown")
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    cfg, local = load_run_config(run_id)
    out = fb.rollout(run_id, checkpoint_path(run_id, local), seed=0, envs=16, steps=20, commands="protocol")
    verdict_env = env_for_check(cfg, 16, 1, PROTOCOL)  # check_policy's gait env at evaluation seed 0
    verdict_env.finish_curriculum()  # as measure_gait
    ref = fb.draws_of(verdict_env)
    assert set(out["draws"]) == set(ref) == {"com_x", "com_y", "com_z", "strength_min", "strength_mean",
                                              "offset_max_abs", "friction", "restitution"}
    assert all(np.array_equal(out["draws"][k], ref[k]) for k in ref)
    other = fb.rollout(run_id, None, seed=1, envs=16, steps=1, commands="protocol")
    assert not np.array_equal(other["draws"]["friction"], ref["friction"])  # another seed: other robots
