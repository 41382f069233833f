"""run.select_checkpoint: validation on its own seeds picks the run's policy; every consumer loads that one.

The walk-check verdict itself is tested in test_walk_check.py; here a stand-in verdict says which validated
checkpoint walks at how many seeds, since the scheduling, not the gait, is under test."""

from __future__ import annotations

import re

import pytest
import torch

from lab.training import checkpoint_selection as selection
from lab.store import tracking
from lab.config.presets import resolve
from lab.evaluation.policies import checkpoint_path, load_policy
from lab.store.run_record import SELECTED_BY, SELECTED_CHECKPOINT, SELECTED_ITERATION, WALKS, load_run_config
from lab.training.train import train
from trainers.errors import UserInputError
from trainers.names import ENV_STEPS_PER_S
from trainers.ppo.runner import checkpoints, read_checkpoint

# 6 iterations saved each; validation every 2nd from iteration index 0 (no curricula in smoke) and the last
SIX = ["run.iterations=6", "run.save_interval=1", "run.validation_every=2", "run.select_checkpoint=validation",
       "run.validation_robots=3", "run.gait_eval_steps=0"]


def _stand_in(monkeypatch, scores: list[int]):
    """check_policy replaced: the k-th validated checkpoint scores scores[k] of 5 (3 protocol robots, trot,
    falls): robots tracking = min(score, 3), then trots, then few falls."""
    calls: list[tuple[int, int]] = []

    def fake(cfg, policy_for, seed=0, *args, protocol_robots=1, **kwargs):
        n = scores[len(calls)]
        calls.append((seed, protocol_robots))
        return {"robots_tracking": min(n, 3), "trots": n >= 4, "few_falls": n >= 5, "walks": n == 5}

    monkeypatch.setattr(selection, "check_policy", fake)
    return calls


def _tags(run_id):
    return tracking.get_run(run_id).data.tags


def _iterations_run(run_id) -> int:
    return len(tracking.client().get_metric_history(run_id, ENV_STEPS_PER_S))


def test_validation_stops_at_the_first_checkpoint_that_walks(lab_env, monkeypatch):
    calls = _stand_in(monkeypatch, [3, 5, 5, 5])  # iteration index 0: three robots track, no trot; index 2: walks
    run_id = train(resolve("baseline", "smoke", 0, SIX), console=False)
    assert calls == [(100, 3), (100, 3)]  # validated at 0 and 2 (seed 100, 3 protocol robots), then stopped
    assert _iterations_run(run_id) == 3
    tags = _tags(run_id)
    assert (tags[SELECTED_CHECKPOINT], tags[SELECTED_ITERATION]) == ("model_2.pt", "3")
    assert tags[SELECTED_BY] == "validation: the first checkpoint that walks at seed 100, 3 protocol robots"
    assert selection.validated(run_id) == {0: 3, 2: 5}
    assert tracking.get_run(run_id).info.status == "FINISHED"


def test_no_checkpoint_walks_the_best_scoring_is_the_runs_policy_not_the_last(lab_env, monkeypatch):
    _stand_in(monkeypatch, [1, 4, 4, 2])  # indices 0, 2, 4, 5: 4 of 5 at 2 and 4 -> the latest of those, 4
    run_id = train(resolve("baseline", "smoke", 0, SIX), console=False)
    assert _iterations_run(run_id) == 6  # nothing walked: trained to the end
    tags = _tags(run_id)
    assert tags[SELECTED_CHECKPOINT] == "model_4.pt"
    assert tags[SELECTED_BY] == ("validation: none walks at seed 100, 3 protocol robots; the latest of the best "
                                 "score (4 of 5)")
    _, local = load_run_config(run_id)
    assert checkpoint_path(run_id, local).endswith("model_4.pt")
    assert checkpoints(local)[-1].endswith("model_5.pt")  # the last exists, and is not the one loaded
    _, _, _, runner = load_policy(run_id)  # what eval, distill, export and replay load
    loaded = runner.alg.get_policy().state_dict()
    for name, saved in (("model_4.pt", True), ("model_5.pt", False)):
        weights = read_checkpoint(f"{local}/{name}")["actor_state_dict"]
        same = all(torch.equal(loaded[k], weights[k]) for k in weights)
        assert same is saved, name


def test_last_selects_the_last_and_validation_leaves_the_training_unchanged(lab_env):
    base = ["run.iterations=3", "run.save_interval=1"]
    last = train(resolve("with_aux", "smoke", 0, [*base, "run.gait_eval_steps=0"]), console=False)
    # the real verdict at validation seeds, and the end-of-run walk-check: neither may touch the training
    validated = train(resolve("with_aux", "smoke", 0, [*base, "run.select_checkpoint=validation",
                                                        "run.validation_every=1"]), console=False)
    assert _tags(last)[SELECTED_CHECKPOINT] == "model_2.pt" and _tags(last)[SELECTED_BY] == "last"
    assert set(selection.validated(validated)) == {0, 1, 2}  # three smoke iterations do not walk: all checked
    a, b = (read_checkpoint(f"{load_run_config(r)[1]}/model_2.pt")["actor_state_dict"] for r in (last, validated))
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert _tags(validated)[WALKS] == "no"  # the end-of-run walk-check at the evaluation seeds
    assert WALKS not in _tags(last)  # gait_eval_steps=0: no end-of-run check


def test_the_end_of_run_check_says_walks_when_every_evaluation_seed_walks(lab_env, monkeypatch):
    def fake(cfg, policy_for, seed=0, *args, training_gait=False, **kwargs):
        row = {"walks": seed != 1 or cfg.run.seed == 0, "gait": {"falls_per_env_minute": 0.0},
               "speed": [{"cmd_vx": 0.6, "base_vx": 0.55 + 0.01 * seed, "abs_vy": 0.02},
                         {"cmd_vx": -0.6, "base_vx": -0.47, "abs_vy": 0.04}]}
        if training_gait:
            row["training_gait"] = {"falls_per_env_minute": 0.5, "stance_slip_m_s": 0.1, "trots": 1.0}
        return row

    monkeypatch.setattr(selection, "check_policy", fake)
    walks = train(resolve("baseline", "smoke", 0, ["run.iterations=1"]), console=False)
    misses = train(resolve("baseline", "smoke", 1, ["run.iterations=1"]), console=False)  # seed 1 fails at eval seed 1
    assert (_tags(walks)[WALKS], _tags(misses)[WALKS]) == ("yes", "no")
    metrics = tracking.get_run(misses).data.metrics
    assert metrics[selection.WALK_SEEDS_WALKED] == 2
    assert metrics["walk/training_commands/falls_per_env_minute"] == 0.5
    # the verdict's numbers, one step per evaluation seed: by how much each speed passed or failed
    forward = tracking.client().get_metric_history(misses, "walk/protocol/forward_vx")
    assert sorted((m.step, round(m.value, 6)) for m in forward) == [(0, 0.55), (1, 0.56), (2, 0.57)]
    assert metrics["walk/protocol/backward_vx"] == -0.47 and metrics["walk/protocol/backward_abs_vy"] == 0.04


@pytest.mark.parametrize("overrides, message", [
    (["run.select_checkpoint=best"], "run.select_checkpoint must be one of last, validation, got 'best'"),
    (["run.select_checkpoint=validation", "run.validation_seed=1"],
     "run.validation_seed 1 shares env seeds [1, 2, 4] with the evaluation seeds [0, 1, 2]"),
    (["run.select_checkpoint=validation", "run.validation_seed=4"],
     "run.validation_seed 4 shares env seeds [4, 5] with the evaluation seeds"),  # gait of 4 = training gait of 2
    (["run.select_checkpoint=validation", "run.save_interval=2", "run.validation_every=3"],
     "run.validation_every (3) must be a multiple of run.save_interval (2)"),
    (["run.select_checkpoint=validation", "run.validation_robots=0"], "run.validation_robots must be >= 1, got 0"),
    (["run.protocol_eval_steps=0"], "run.protocol_eval_steps must be >= 1, got 0"),
])
def test_selection_settings_that_cannot_work_are_one_line(overrides, message):
    with pytest.raises(UserInputError, match=re.escape(message)):
        resolve("baseline", "smoke", 0, overrides)
