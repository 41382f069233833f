"""`lab walk-check`: every checkpoint of a run, in order, with its training time and the walking verdict."""

from __future__ import annotations

from lab.walk_check import walk_check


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
