"""`lab bench env`: full env step throughput against raw MuJoCo physics on the same Batch and states.

The run alternates blocks. (b) ``block`` full env steps (actuator model every substep, observations,
rewards, resets, randomization) under a walking-like action distribution, timed, while the torques
of every substep are recorded. (a) The physics state from before the block is restored and the same
Batch shards replay the block's substeps with the recorded torques held (``ctrl`` set, ``step()``,
each shard on its thread as in the env), timed: raw physics over the same trajectory. Then the state after (b) is restored and the next block
follows. ``ratio`` = env steps/s of (b) / env steps/s of (a) (one env step = ``decimation`` substeps).

Walking-like actions: a trot pattern a = 0.8 sin(2 pi 2 Hz t + phase) on thighs and calves, diagonal
legs in phase, plus N(0, 0.3) noise, so the robot steps, makes and breaks contacts and falls at times.
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np
import torch

from trainers.env.config import EnvConfig
from trainers.env.go2_env import GO2Env
from trainers.robot.model import ContactOptions

STATE_FIELDS = ("qpos", "qvel", "qacc_warmstart", "ctrl", "time")


class _RecordingBatch:
    """Stands in for one shard's Batch: records ``ctrl`` before every ``step()``, forwards the rest."""

    def __init__(self, batch, ctrl):
        self._batch, self._ctrl, self.record = batch, ctrl, None

    def step(self, *args, **kwargs):
        if self.record is not None:
            self.record.append(self._ctrl.clone())
        return self._batch.step(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self._batch, name)


def walking_like_actions(t: float, num_envs: int, rng: np.random.Generator) -> torch.Tensor:
    """Actions (num_envs, 12) of a noisy trot at 2 Hz (diagonal pairs FL+RR and FR+RL in phase)."""
    leg_phase = np.array([0.0, np.pi, np.pi, 0.0])  # FL, FR, RL, RR
    s = np.sin(2 * np.pi * 2.0 * t + leg_phase)
    pattern = np.stack([np.zeros(4), 0.8 * s, -0.8 * s], axis=1).reshape(12)
    a = pattern[None, :] + rng.normal(0.0, 0.3, (num_envs, 12))
    return torch.from_numpy(a.astype(np.float32))


def bench_env(num_envs: int = 1024, terrain: str = "flat", seconds: float = 20.0, threads: int = 0,
              shards: int | None = None, actuator: str = "net", block: int = 10, warmup_steps: int = 25, seed: int = 0,
              progress: bool = True, sim: ContactOptions | None = None, backend: str = "batch",
              device: str = "cpu") -> dict:
    """Measure raw physics and full env throughput; return the JSON-able result."""
    torch.set_num_threads(1)  # MuJoCo uses the cores during collection (BENCHMARKS.md, "Environment throughput")
    cfg = EnvConfig(num_envs=num_envs, seed=seed, nthread=threads, sim=sim or ContactOptions())
    cfg.shards = cfg.shards if shards is None else shards
    cfg.terrain.kind = terrain
    cfg.robot.actuator = actuator
    cfg.backend, cfg.warp.device = backend, device
    t_build = time.perf_counter()
    env = GO2Env(cfg)
    build_s = time.perf_counter() - t_build
    rng = np.random.default_rng(seed)
    sim = env.sim
    views = {name: sim.views(name) for name in STATE_FIELDS}  # per shard
    batches = list(sim.batches)
    recorders = [_RecordingBatch(b, c) for b, c in zip(batches, views["ctrl"])]
    sim.batches = recorders

    def snapshot():
        return {name: [v.clone() for v in vs] for name, vs in views.items()}

    def restore(state):
        for name, vs in views.items():
            for v, saved in zip(vs, state[name]):
                v[...] = saved
        for b in batches:
            b.forward()

    def replay(k):
        ctrl = views["ctrl"][k]
        for tau in torques[k]:
            ctrl[...] = tau
            batches[k].step()
    t_sim = 0.0
    for _ in range(warmup_steps):
        env.step(walking_like_actions(t_sim, num_envs, rng))
        t_sim += env.dt
    contact_stats = {"speed": 0.0, "depth": 0.0, "n": 0}
    env_time = raw_time = 0.0
    env_steps = raw_substeps = 0
    start = time.perf_counter()
    last_report = start
    while time.perf_counter() - start < seconds:
        actions = [walking_like_actions(t_sim + k * env.dt, num_envs, rng) for k in range(block)]
        before = snapshot()
        for r in recorders:
            r.record = []
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        env_time += time.perf_counter() - t0
        _accumulate_contact_figures(env, contact_stats)
        torques = [r.record for r in recorders]
        for r in recorders:
            r.record = None
        env_steps += block
        t_sim += block * env.dt
        after = snapshot()
        restore(before)
        t0 = time.perf_counter()
        sim.parallel(replay)
        raw_time += time.perf_counter() - t0
        raw_substeps += len(torques[0])
        restore(after)
        if progress and time.perf_counter() - last_report > 5.0:
            last_report = time.perf_counter()
            print(f"  bench: {last_report - start:.0f}/{seconds:.0f} s, env {num_envs * env_steps / env_time:,.0f} "
                  f"steps/s, raw {num_envs * raw_substeps / cfg.decimation / raw_time:,.0f} steps/s", file=sys.stderr)
    env_rate = num_envs * env_steps / env_time
    raw_rate = num_envs * raw_substeps / cfg.decimation / raw_time
    return _bench_result(env, cfg, env_rate, raw_rate, build_s, env_steps, contact_stats)


def _bench_result(env: GO2Env, cfg: EnvConfig, env_rate: float, raw_rate: float, build_s: float, env_steps: int,
                  contact_stats: dict) -> dict:
    """``bench_env``'s JSON-able result: the setup, both rates and their ratio, memory, the stance feet's figures."""
    return {
        "num_envs": cfg.num_envs,
        "terrain": cfg.terrain.kind,
        "backend": cfg.backend,
        "device": cfg.warp.device if cfg.backend == "warp" else "cpu",
        "threads": env.nthread,
        "shards": env.sim.nshard,
        "actuator": cfg.robot.actuator,
        "cone": cfg.sim.cone,
        "impratio": cfg.sim.impratio,
        "raw_physics_env_steps_per_s": round(raw_rate, 1),
        "env_steps_per_s": round(env_rate, 1),
        "ratio": round(env_rate / raw_rate, 4),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "build_s": round(build_s, 2),
        "measured_env_steps": env_steps * cfg.num_envs,
        "nan_resets": env.nan_reset_total,
        "stance_foot_speed_m_s": round(contact_stats["speed"] / max(contact_stats["n"], 1), 4),
        "stance_foot_depth_mm": round(1000 * contact_stats["depth"] / max(contact_stats["n"], 1), 2),
    }


def _accumulate_contact_figures(env: GO2Env, stats: dict) -> None:
    """Add the current step's feet in contact: their speed and their penetration below the terrain."""
    sd, S = env.sensordata, env.index
    contact = sd[:, S.foot_contact[:, 0]] > 0  # (N, 4)
    speed = torch.linalg.vector_norm(sd[:, S.foot_vel], dim=2)
    pos = sd[:, S.foot_pos]
    depth = (env.terrain.height_at(pos[..., :2]) - (pos[..., 2] - env.foot_radius)).clamp(min=0.0)
    stats["speed"] += float(speed[contact].sum())
    stats["depth"] += float(depth[contact].sum())
    stats["n"] += int(contact.sum())
