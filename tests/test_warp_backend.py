"""env.backend=warp (MuJoCo Warp on warp's CPU device) against the batch backend: issue 14's parity checks.

`make test-warp` runs these (it installs the GPU extra and keeps warp's kernel cache in data/warp-cache: the
first run compiles for ~5 minutes); `make test` leaves them out (`-m "not warp"`), and a plain pytest skips
them where mujoco_warp is not installed. Bounds are the measured ones of BENCHMARKS.md ("GPU physics backend") with their reasons.
"""

from __future__ import annotations

import dataclasses
import os

import mujoco
import numpy as np
import pytest
import torch

pytest.importorskip("mujoco_warp")
pytestmark = pytest.mark.warp

from trainers.env.config import EnvConfig  # noqa: E402
from trainers.env.go2_env import GO2Env  # noqa: E402
from trainers.names import ENV_TERMS  # noqa: E402

STATE = ("qpos", "qvel", "qacc_warmstart", "ctrl")


def _env(backend: str, iterations: int | None = None, n: int = 8, episode_length_s: float = 20.0) -> GO2Env:
    cfg = EnvConfig(num_envs=n, seed=0, shards=1, backend=backend, episode_length_s=episode_length_s)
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
        self.sensors = np.zeros(batch_env.model.nsensordata)

    def step(self) -> None:
        for name in STATE:
            self.w.views(name)[0][:] = self.a.views(name)[0]
        self.inner.step()
        self.w.step()
        self.q = max(self.q, float((self.a.views("qpos")[0] - self.w.views("qpos")[0]).abs().max()))
        self.dq = max(self.dq, float((self.a.views("qvel")[0] - self.w.views("qvel")[0]).abs().max()))
        sd = self.w.pull("sensordata", torch.empty_like(self.a.views("sensordata")[0]))
        self.sensors = np.maximum(self.sensors, (self.a.views("sensordata")[0] - sd).abs().max(0).values.numpy())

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
    # sensors of the step: contact sensors (found flags and net forces) measured within 0.021 N (of ~40 N a
    # foot), the rest (frame positions and velocities) within 1.6e-6
    m, contact = a.model, np.zeros(a.model.nsensordata, dtype=bool)
    for i in np.where(m.sensor_type == mujoco.mjtSensor.mjSENS_CONTACT)[0]:
        contact[m.sensor_adr[i]:m.sensor_adr[i] + m.sensor_dim[i]] = True
    assert lock.sensors[contact].max() <= 0.1 and lock.sensors[~contact].max() <= 1e-4


def test_the_env_on_warp_has_the_batch_envs_layout_rewards_resets_and_terminations():
    # 0.5-s episodes: every env times out and is reset (new draws, a new start) at steps 25, 50, 75 and 100;
    # at step 12 robot 3 is turned upside down in both envs, so the flip termination fires in both
    a, w = (_env(b, episode_length_s=0.5) for b in ("batch", "warp"))
    obs_a, obs_w = a.get_observations(), w.get_observations()
    assert {k: (v.shape, v.dtype) for k, v in obs_a.items()} == {k: (v.shape, v.dtype) for k, v in obs_w.items()}
    dt_w = torch.tensor([abs(a.weights[t] * a.dt) for t in ENV_TERMS], dtype=torch.float64)
    jq = a.index.joint_qpos
    worst_q = worst_term = after_reset_q = 0.0
    flipped = False
    for t, act in enumerate(_actions(100)):
        if t == 12:
            for e in (a, w):
                q = e.qpos[3].numpy().copy()
                q[3:7] = (0.0, 1.0, 0.0, 0.0)  # 180 degrees about x: gravity along the base's +z
                e.sim.push("qpos", np.array([3]), torch.as_tensor(q[None]))
        _, _, done_a, ex_a = a.step(torch.from_numpy(act))
        _, _, done_w, _ = w.step(torch.from_numpy(act))
        assert torch.equal(done_a, done_w), f"reset / termination decisions differ at policy step {t + 1}"
        if t == 12:
            flipped = bool(done_a[3]) and not bool(ex_a["time_outs"][3])
        if done_a.all():  # every env was just reset: both start again from the same draws and pose
            after_reset_q = max(after_reset_q, float((a.qpos - w.qpos).abs().max()))
        assert torch.equal(a._ep_len, w._ep_len)
        if t < 10:  # the first episode's first 10 steps, before touchdown
            worst_q = max(worst_q, float((a.qpos[:, jq] - w.qpos[:, jq]).abs().max()))
            terms = torch.stack([(a.last_terms[k] - w.last_terms[k]).abs() for k in ENV_TERMS], 1) * dt_w
            worst_term = max(worst_term, float(terms.max()))
    assert flipped
    assert after_reset_q <= 1e-6  # float32 storage of the same start
    # measured (BENCHMARKS.md, 2026-12-16): 2.6e-4 rad, from a joint whose dry friction (frictionloss 0.2 N m)
    # sticks in one engine and slips in the other at the second physics step (the 10-iteration solve stops at
    # different points); weighted reward terms 5e-6. Later in an episode (contacts) the two trajectories part
    # by up to 0.03 rad (float32 vs float64 grown by contact events: the third episode does so from its
    # 5th step), so a trajectory bound holds for this seed's first episode only; the physics itself is
    # compared step by step from the same state above.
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


def test_bench_env_measures_the_warp_backend():
    from lab.tools.bench import bench_env

    out = bench_env(num_envs=8, seconds=1.0, backend="warp", device="cpu", progress=False, warmup_steps=2)
    assert (out["backend"], out["device"], out["shards"]) == ("warp", "cpu", 1)
    # full env steps and the raw replay of their recorded torques were both timed, with no blow-up
    assert out["measured_env_steps"] >= 8 * 10 and out["env_steps_per_s"] > 0 and out["raw_physics_env_steps_per_s"] > 0
    assert out["nan_resets"] == 0


def test_the_env_steps_warp_arrays_in_place_and_randomizes_the_warp_model():
    # device-resident state: the substep loop's qpos / qvel / ctrl are the warp Data's own memory, and the
    # randomizer's draws land in the warp Model's per-world arrays (what mujoco_warp.step reads), not in a copy
    cfg = EnvConfig(num_envs=4, seed=0, shards=1, backend="warp")
    cfg.terrain.kind = "flat"
    e = GO2Env(cfg)
    d, m = e.sim.d, e.sim.m
    assert e.device == torch.device("cpu") and e.qpos.dtype == torch.float64
    for name in ("qpos", "qvel", "ctrl"):
        assert e._shard_state[0][name].data_ptr() == getattr(d, name).ptr
    mu, _ = e.randomizer.contact_coefficients(slice(None))
    feet = e.index.foot_geoms
    assert np.allclose(m.geom_friction.numpy()[:, feet, 0], mu.numpy()[:, None], rtol=0, atol=1e-6)
    assert len(set(np.round(mu.numpy(), 4))) == 4  # four envs, four draws: per-world rows, not one shared row
    com = m.body_ipos.numpy()[:, e.index.base_body] - e.model.body_ipos[e.index.base_body]
    assert np.allclose(com, e.randomizer.com_displacement.numpy(), atol=1e-6)
    e.step(torch.zeros(4, 12))
    assert np.array_equal(e.qpos.numpy(), d.qpos.numpy().astype(np.float64))  # the env's copy of warp's state
    assert np.array_equal(e._shard_state[0]["ctrl"].numpy(), d.ctrl.numpy())  # the last substep's torques
