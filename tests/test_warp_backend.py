"""env.backend=warp (MuJoCo Warp on warp's CPU device) against the batch backend: issue 14's parity checks.

`make test-warp` runs these (it installs the GPU extra and keeps warp's kernel cache in data/warp-cache: the
first run compiles for ~5 minutes); `make test` leaves them out (`-m "not warp"`), and a plain pytest skips
them where mujoco_warp is not installed. Bounds are the measured ones of BENCHMARKS.md ("GPU physics backend") with their reasons.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
import torch

pytest.importorskip("mujoco_warp")
pytestmark = pytest.mark.warp

from trainers.env.config import EnvConfig  # noqa: E402
from trainers.env.go2_env import GO2Env  # noqa: E402
from trainers.names import ENV_TERMS  # noqa: E402

STATE = ("qpos", "qvel", "qacc_warmstart", "ctrl")


def _env(backend: str, iterations: int | None = None, n: int = 8) -> GO2Env:
    cfg = EnvConfig(num_envs=n, seed=0, shards=1, backend=backend)
    cfg.terrain.kind = "flat"
    if iterations is not None:  # the Newton solve run to convergence (the env's default stops at 10)
        cfg.sim = dataclasses.replace(cfg.sim, iterations=iterations, ls_iterations=50)
    return GO2Env(cfg)


def _actions(steps: int, n: int = 8) -> np.ndarray:
    return np.random.default_rng(1).normal(0.0, 0.5, (steps, n, 12)).astype(np.float32)


class _Lockstep:
    """Stands in for the batch env's shard: before each physics step the warp worlds get the batch's state
    (qpos, qvel, warm start, ctrl), both step, and the largest one-step differences are kept."""

    def __init__(self, batch_env: GO2Env, warp_env: GO2Env):
        self.a, self.w, self.inner = batch_env.sim, warp_env.sim, batch_env.sim.batches[0]
        for name in STATE:
            self.a.views(name), self.w.views(name)
        self.q = self.dq = 0.0

    def step(self) -> None:
        for name in STATE:
            self.w.views(name)[0][:] = self.a.views(name)[0]
        self.w.upload(STATE)
        self.inner.step()
        self.w.step()
        self.q = max(self.q, float(np.abs(self.a.views("qpos")[0] - self.w.views("qpos")[0]).max()))
        self.dq = max(self.dq, float(np.abs(self.a.views("qvel")[0] - self.w.views("qvel")[0]).max()))

    def __getattr__(self, name):
        return getattr(self.inner, name)


def test_one_physics_step_from_the_same_state_agrees_with_the_solver_converged():
    # 8 robots, 50 policy steps (200 physics steps) of random actions, falling, touching down, stepping:
    # measured 7.2e-7 rad and 1.5e-4 rad/s (float32 against float64); at the env's 10 Newton iterations the two
    # engines stop at different points of the same solve (up to 1.9 rad/s apart at contact-rich steps)
    a, w = _env("batch", iterations=100), _env("warp", iterations=100)
    lock = _Lockstep(a, w)
    a.sim.batches = [lock]
    for act in _actions(50):
        a.step(torch.from_numpy(act))
    assert lock.q <= 1e-5 and lock.dq <= 1e-3


def test_the_env_on_warp_has_the_batch_envs_layout_rewards_resets_and_terminations():
    a, w = _env("batch"), _env("warp")
    obs_a, obs_w = a.get_observations(), w.get_observations()
    assert {k: (v.shape, v.dtype) for k, v in obs_a.items()} == {k: (v.shape, v.dtype) for k, v in obs_w.items()}
    dt_w = np.array([a.weights[t] * a.dt for t in ENV_TERMS])
    worst_q, worst_term = 0.0, 0.0
    for t, act in enumerate(_actions(100)):
        _, _, done_a, _ = a.step(torch.from_numpy(act))
        _, _, done_w, _ = w.step(torch.from_numpy(act))
        assert torch.equal(done_a, done_w), f"reset / termination decisions differ at policy step {t + 1}"
        if t < 10:  # before touchdown (~0.2 s): float32 rounding and the solve's stopping point only
            jq = a.index.joint_qpos
            worst_q = max(worst_q, float(np.abs(a.qpos[:, jq] - w.qpos[:, jq]).max()))
            terms = np.stack([np.abs(a.last_terms[k] - w.last_terms[k]) for k in ENV_TERMS], 1) * np.abs(dt_w)
            worst_term = max(worst_term, float(terms.max()))
    # measured (BENCHMARKS.md): 2.6e-4 rad, from one joint whose dry friction (frictionloss 0.2 N m) sticks
    # in one engine and slips in the other at the second physics step; weighted terms 1e-5
    assert worst_q <= 1e-3 and worst_term <= 1e-4


@pytest.mark.parametrize("config", ["baseline", "no_aux", "with_aux"])
def test_smoke_training_on_warp(config, tmp_path):
    import subprocess
    import sys

    env = {**os.environ, "IDH_DATA_DIR": str(tmp_path / "data"), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.run([sys.executable, "-m", "lab.cli", "train", "--config", config, "--profile", "smoke",
                           "--set", "env.backend=warp"], capture_output=True, text=True, env=env, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "it     3/3" in proc.stdout and "finished run" in proc.stdout
