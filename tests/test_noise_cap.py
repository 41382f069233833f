"""The exploration-noise cap: its schedule by hand, its validation, and that it bounds the std PPO uses."""

from __future__ import annotations

import contextlib
import io

import pytest
import torch

from lab.config.presets import resolve
from lab.config.rsl import to_rsl_rl
from trainers.env.go2_env import GO2Env
from trainers.errors import UserInputError
from trainers.ppo.noise_cap import noise_std_cap
from trainers.ppo.runner import IDHRunner


def test_the_cap_is_none_before_its_window_then_linear_then_its_end():
    cap, window = (0.8, 0.3), (230, 280)
    assert noise_std_cap(cap, window, 0) is None and noise_std_cap(cap, window, 229) is None
    assert noise_std_cap(cap, window, 230) == pytest.approx(0.8)
    assert noise_std_cap(cap, window, 255) == pytest.approx(0.55)  # 0.8 + (0.3 - 0.8) * 25 / 50
    assert noise_std_cap(cap, window, 280) == pytest.approx(0.3)
    assert noise_std_cap(cap, window, 300) == pytest.approx(0.3)
    assert noise_std_cap((0.0, 0.0), (0, 0), 100) is None  # no cap configured
    assert noise_std_cap((0.5, 0.5), (0, 0), 0) == pytest.approx(0.5)  # a constant cap from the start


@pytest.mark.parametrize("assignment, needle", [
    ("ppo.noise_std_cap=-0.5,0.3", "noise_std_cap must be two stds > 0"),
    ("ppo.noise_std_cap=0.5,0", "noise_std_cap must be two stds > 0"),
    ("ppo.noise_std_cap_iterations=280,230", "noise_std_cap_iterations must be a \\(low, high\\) pair"),
])
def test_bad_caps_are_one_line(assignment, needle):
    overrides = ["ppo.noise_std_cap=0.8,0.3", assignment]
    with pytest.raises(UserInputError, match=needle) as err:
        resolve("baseline", "smoke", 0, overrides)
    assert "\n" not in str(err.value)


def _runner(*overrides: str) -> IDHRunner:
    cfg = resolve("with_aux", "smoke", 0, list(overrides))
    with contextlib.redirect_stdout(io.StringIO()):
        return IDHRunner(GO2Env(cfg.env), to_rsl_rl(cfg), log_dir=None)


def _learn_recording(runner: IDHRunner, iterations: int) -> list[dict]:
    """Run ``iterations`` iterations; per iteration: the cap in force, the std PPO used, the last step's log."""
    recorded: list[dict] = []
    last_log: dict = {}
    log, step = runner.logger.log, runner.alg.process_env_step

    def step_then_keep(obs, rewards, dones, extras):
        step(obs, rewards, dones, extras)
        last_log.update(extras.get("log", {}))

    def keep(*args, **kwargs):
        recorded.append({"cap": runner.alg.std_cap, "std": kwargs["action_std"].detach().clone(), "log": dict(last_log)})
        last_log.clear()
        log(*args, **kwargs)

    runner.alg.process_env_step, runner.logger.log = step_then_keep, keep
    with contextlib.redirect_stdout(io.StringIO()):
        runner.learn(iterations)
    return recorded


def test_the_cap_bounds_the_std_of_sampling_and_of_the_update_and_is_logged():
    # init std 1.0, cap 0.4 from iteration 0: every std PPO sees is min(1.0, 0.4) = 0.4 (the learned parameter
    # gets no gradient above the cap, so it stays above it)
    runner = _runner("ppo.noise_std_cap=0.4,0.4", "ppo.noise_std_cap_iterations=0,0", "run.iterations=2")
    recorded = _learn_recording(runner, 2)
    assert len(recorded) == 2
    for entry in recorded:
        torch.testing.assert_close(entry["std"], torch.full_like(entry["std"], 0.4))  # (minibatch, 12)
        assert entry["log"]["curriculum/noise_std_cap"] == pytest.approx(0.4)
    assert bool((runner.alg._raw_actor.distribution.std_param > 0.4).all())


def test_no_cap_leaves_rsl_rls_bound_and_logs_nothing():
    runner = _runner("run.iterations=1")
    recorded = _learn_recording(runner, 1)
    assert runner.alg._raw_actor.distribution.std_range[1] == 1e6  # rsl-rl 5.5.1's default bound
    assert recorded[0]["cap"] is None and "curriculum/noise_std_cap" not in recorded[0]["log"]
    assert float(recorded[0]["std"].min()) > 0.9  # init 1.0, one update of learning: not clamped to anything


def test_a_resumed_run_continues_the_cap_where_it_stood(tmp_path):
    overrides = ("ppo.noise_std_cap=0.9,0.5", "ppo.noise_std_cap_iterations=2,6")
    runner = _runner(*overrides)
    runner.current_learning_iteration = 4
    path = str(tmp_path / "model_4.pt")
    runner.save(path)
    other = _runner(*overrides, "run.iterations=7")
    assert other.resume_from(path) == 5
    recorded = _learn_recording(other, 2)
    # iteration 5: 0.9 + (0.5 - 0.9) * 3 / 4 = 0.6; iteration 6: the end, 0.5
    assert [r["cap"] for r in recorded] == pytest.approx([0.6, 0.5])
    assert [float(r["std"].max()) for r in recorded] == pytest.approx([0.6, 0.5])
