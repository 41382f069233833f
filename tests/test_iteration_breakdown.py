"""benchmarks/iteration_breakdown.py times the parts it names, as often as an iteration runs them."""

from __future__ import annotations

import pytest

from lab.config.presets import resolve


def test_each_part_is_timed_once_per_call_of_an_iteration(benchmark_script):
    ib = benchmark_script("iteration_breakdown")
    cfg = resolve("baseline", "smoke", 0)
    steps, decimation = cfg.ppo.num_steps_per_env, cfg.env.decimation  # 8 policy steps x 4 substeps
    out = ib.breakdown("baseline", "smoke", [], iterations=2, top=3)
    calls = out["calls_per_iteration"]
    assert calls["act"] == calls["env step"] == calls["substeps wall"] == steps
    # each of the two shards steps its physics and its actuator model once per substep
    for k in (0, 1):
        assert calls[f"physics shard {k}"] == calls[f"actuator shard {k}"] == steps * decimation
    assert calls["update"] == 1
    parts = out["parts_s"]
    assert all(v >= 0 for v in parts.values())
    # the env step holds the substeps: env math is what is left of it
    assert parts["env math"] == pytest.approx(parts["env step"] - parts["substeps wall"], abs=2e-3)
    assert parts["env step"] + parts["act"] + parts["update"] <= out["iteration_s"] + 1e-3
    assert len(out["update_top_ops"]) == 3 and sum(op["share"] for op in out["update_top_ops"]) <= 1.0


def test_the_warp_backend_is_refused_in_one_line(benchmark_script):
    ib = benchmark_script("iteration_breakdown")

    class NoShards:  # what instrument() sees of a backend without Batch shards
        pass

    env = type("Env", (), {"sim": NoShards()})()
    with pytest.raises(ib.UserInputError, match="env.backend=batch"):
        ib.instrument(env, None, ib.Timers())
