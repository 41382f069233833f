"""`lab walk-check`: every checkpoint of a run, in order, with its training time and the walking verdict."""

from __future__ import annotations

from lab.walk_check import describe, first_walking_at_every_seed, walk_check, walk_check_seeds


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
    rows = walk_check_seeds(run_id, every=2, seeds=(0, 1), eval_steps=300, gait_envs=2, gait_steps=20)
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
