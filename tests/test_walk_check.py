"""`lab walk-check`: every checkpoint of a run, in order, with its training time and the walking verdict."""

from __future__ import annotations

import numpy as np
import pytest

from lab.evaluation.evaluate import PROTOCOL
from lab.evaluation.policies import load_policy
from lab.evaluation.walk_check import (DRAWS, check_checkpoint, describe, first_walking_at_every_seed,
                             protocol_rollout_over_robots, protocol_speed_over_robots, summarize_over_robots,
                             walk_check, walk_check_seeds)
from lab.store.run_record import load_run_config
from trainers.errors import UserInputError
from trainers.ppo.runner import checkpoints


def test_every_checkpoint_in_order_with_time_and_verdict(smoke_teacher, monkeypatch):
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    rows = walk_check(run_id, eval_steps=600, gait_envs=2, gait_steps=20)
    # the smoke profile saves every iteration: 3 iterations, 16 envs x 8 steps each
    assert [r["iteration"] for r in rows] == [1, 2, 3]
    assert [r["env_steps"] for r in rows] == [128, 256, 384]
    assert rows[0]["minutes"] <= rows[1]["minutes"] <= rows[2]["minutes"]
    for r in rows:  # 600 steps = 12 s: +0.6 from 0 to 5 s, -0.6 from 5 to 10 s, +0.6 again: two commands
        assert sorted(s["cmd_vx"] for s in r["speed"]) == [-0.6, 0.6]
        assert r["walks"] == (r["tracks_speed"] and r["trots"] and r["few_falls"])
        assert not r["tracks_speed"]  # three iterations of 16 robots do not walk at 0.6 m/s


def test_several_eval_seeds_give_a_row_each_and_walk_only_together(smoke_teacher, monkeypatch):
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    heard = []
    rows = walk_check_seeds(run_id, every=2, seeds=(0, 1), on_row=heard.append, eval_steps=300, gait_envs=2,
                            gait_steps=20)
    assert heard == rows  # each row reported as it was measured (here seed order is checkpoint order too)
    # every 2nd of checkpoints 0, 1, 2 (iterations 1-3) is 2: the first, saved before any update, is skipped
    assert [(r["iteration"], r["seed"]) for r in rows] == [(3, 0), (3, 1)]
    assert rows[0]["gait"] != rows[1]["gait"]  # another seed: other robots, draws and noise
    assert describe(rows[1]).startswith("it    3  seed 1  ")


def test_a_checkpoint_walks_when_it_walks_at_every_seed():
    rows = [{"iteration": 1, "seed": 0, "walks": True}, {"iteration": 1, "seed": 1, "walks": False},
            {"iteration": 2, "seed": 0, "walks": False}, {"iteration": 2, "seed": 1, "walks": True},
            {"iteration": 3, "seed": 0, "walks": True}, {"iteration": 3, "seed": 1, "walks": True}]
    assert first_walking_at_every_seed(rows)["iteration"] == 3
    assert first_walking_at_every_seed(rows[:4]) is None


def test_json_flag_leaves_stdout_to_the_json_alone(smoke_teacher, monkeypatch, capsys):
    import json

    from lab.cli import main

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    assert main(["walk-check", "--run", run_id, "--every", "5", "--eval-steps", "100", "--gait-envs", "1",
                 "--json"]) == 0
    out, err = capsys.readouterr()
    rows = json.loads(out)  # the whole of stdout parses
    assert [r["iteration"] for r in rows] == [3]  # every 5th of 3 checkpoints: only the last
    assert err.splitlines()[0].startswith("it    3  ") and "no checkpoint walks" in err


def test_protocol_over_robots_summarizes_each_robots_tracking_per_command():
    def row(cmd, vx, vy):
        return {"cmd_vx": cmd, "cmd_vy": 0.0, "base_vx": vx, "abs_vy": vy, "error": vx - cmd, "steps": 200}

    robots = [[row(0.6, 0.55, 0.05), row(-0.6, -0.62, 0.02)],  # tracks both
              [row(0.6, 0.45, 0.05), row(-0.6, -0.58, 0.15)],  # 0.15 slow; drifts 0.15 sideways
              [row(0.6, 0.68, 0.10), row(-0.6, -0.75, 0.01)]]  # within (0.08, |vy| at the limit); 0.15 fast
    back, fwd = summarize_over_robots(robots)
    assert (back["cmd_vx"], fwd["cmd_vx"]) == (-0.6, 0.6)
    assert fwd["mean_vx"] == pytest.approx((0.55 + 0.45 + 0.68) / 3) and (fwd["min_vx"], fwd["max_vx"]) == (0.45, 0.68)
    assert fwd["share_tracking"] == pytest.approx(2 / 3) and back["share_tracking"] == pytest.approx(1 / 3)
    assert back["mean_abs_vy"] == pytest.approx((0.02 + 0.15 + 0.01) / 3) and back["robots"] == 3


def test_protocol_over_robots_reads_each_robot_as_the_one_robot_check(smoke_teacher, monkeypatch):
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    last = checkpoints(load_run_config(run_id)[1])[-1]
    # one robot at seed 0 is the one-robot check's robot at env seed 2 (the multi-robot rollout uses seed + 2)
    one = protocol_speed_over_robots(run_id, last, robots=1, eval_steps=600, seed=0)
    ref = check_checkpoint(run_id, last, eval_steps=600, gait_envs=1, gait_steps=5, seed=2)["speed"]
    assert [r["cmd_vx"] for r in one] == [r["cmd_vx"] for r in ref] == [-0.6, 0.6]
    for mine, theirs in zip(one, ref):
        assert mine["mean_vx"] == mine["min_vx"] == mine["max_vx"] == pytest.approx(theirs["base_vx"], abs=1e-12)
    row = check_checkpoint(run_id, last, eval_steps=600, gait_envs=1, gait_steps=5, protocol_robots=3)
    assert [r["robots"] for r in row["speed_robots"]] == [3, 3]
    line = describe({**row, "iteration": 3, "minutes": 0.1, "env_steps": 384})
    assert "protocol over 3 robots: -0.6->" in line
    worst = max(row["speed"], key=lambda r: r["abs_vy"])  # the line names the worst command's sway and drift
    assert f"|vy| {worst['abs_vy']:.2f} (drift {worst['drift_vy']:+.2f})" in line


def test_a_checkpoints_verdict_runs_in_its_config_with_the_overrides(smoke_teacher, monkeypatch):
    """check_checkpoint's ``overrides`` reach the one-robot check and the multi-robot rollout: with randomization
    off, both read other speeds than under the run's own draws (and the same as each other's rerun); a key the
    config does not have is one line."""
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    last = checkpoints(load_run_config(run_id)[1])[-1]
    kw = dict(eval_steps=300, gait_envs=1, gait_steps=5, protocol_robots=2)
    plain = check_checkpoint(run_id, last, **kw)
    off = check_checkpoint(run_id, last, **kw, overrides=("env.randomization.enabled=false",))
    again = check_checkpoint(run_id, last, **kw, overrides=("env.randomization.enabled=false",))
    assert [r["base_vx"] for r in off["speed"]] != [r["base_vx"] for r in plain["speed"]]
    assert [r["mean_vx"] for r in off["speed_robots"]] != [r["mean_vx"] for r in plain["speed_robots"]]
    assert [r["base_vx"] for r in off["speed"]] == [r["base_vx"] for r in again["speed"]]
    with pytest.raises(UserInputError, match="env.nope"):
        check_checkpoint(run_id, last, **kw, overrides=("env.nope=1",))


def test_speed_breakdown_relates_each_draw_to_the_speed_error_by_hand(benchmark_script):
    sb = benchmark_script("speed_breakdown")
    error = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    rows = sb.breakdown(error, {"falling": np.array([6.0, 5, 4, 3, 2, 1]), "flat": np.ones(6)})
    falling, flat = rows
    assert falling["r"] == pytest.approx(-1.0)
    # thirds of 6 robots by rank: x 1, 2 (errors 0.6, 0.5) and x 5, 6 (errors 0.2, 0.1)
    assert falling["low_third_error"] == pytest.approx(0.55) and falling["high_third_error"] == pytest.approx(0.15)
    assert (falling["low_third_max"], falling["high_third_min"]) == (2.0, 5.0)
    assert np.isnan(flat["r"])  # a constant draw has no correlation


def test_protocol_rollout_returns_the_robots_draws_at_the_start(smoke_teacher, monkeypatch):
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    last = checkpoints(load_run_config(run_id)[1])[-1]
    per_robot, draws, reset = protocol_rollout_over_robots(run_id, last, robots=3, eval_steps=100, seed=0)
    assert len(per_robot) == 3 and reset.shape == (3,) and reset.dtype == bool
    fresh = load_policy(run_id, 3, ("env.seed=2", *PROTOCOL), last)[0].randomizer  # the same robots, unstepped
    for name in DRAWS:
        np.testing.assert_array_equal(draws[name], getattr(fresh, name))
    lo, hi = fresh.cfg.friction  # the paper's full range: eval runs the curricula's end state
    assert ((draws["friction"] >= lo) & (draws["friction"] <= hi)).all() and len(set(draws["friction"])) == 3


def test_bench_learn_measures_a_run_at_every_evaluation_seed(smoke_teacher, monkeypatch):
    from lab.tools.bench_learn import measure

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    out = measure(run_id, every=5, eval_seeds=(0, 1), protocol_robots=2, eval_steps=600, gait_envs=2, gait_steps=5)
    # every 5th of 3 checkpoints: only the last (iteration 3), once per seed
    assert [(r["iteration"], r["seed"]) for r in out["checkpoints"]] == [(3, 0), (3, 1)]
    assert [e["seed"] for e in out["end"]] == [0, 1] and [len(e["speed_robots"]) for e in out["end"]] == [2, 2]
    # a checkpoint walks only where it walks at every seed (a 3-iteration smoke policy walks at none)
    assert out["first_walking"] is None and not any(e["walks"] for e in out["end"])


def test_the_protocol_rollout_reads_a_robot_as_lab_eval_does_and_several_robots_each_alike(smoke_teacher, monkeypatch):
    from lab.evaluation.evaluate import _rollout_log
    from lab.evaluation.walk_check import check_policy, env_for_check, protocol_rollout
    from reports.command_tracking import command_tracking

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    _, policy, cfg, _ = load_policy(run_id, 1)
    one = protocol_rollout(env_for_check(cfg, 1, 5, PROTOCOL), policy, 120)[0][0]
    logged = _rollout_log(env_for_check(cfg, 1, 5, PROTOCOL), policy, 120, "x", "", False, "teacher")
    assert one == command_tracking(logged)
    row = check_policy(cfg, lambda env: policy, 5, 120, 2, 10, protocol_robots=3)
    assert row["protocol_robots"] == 3 and row["speed_robots"][0]["robots"] == 3
    assert row["speed"] != one  # other draws: an env draws each parameter for all its robots in turn
    assert row["robots_tracking"] == 0 and not row["tracks_speed"]  # a 3-iteration teacher tracks nothing
