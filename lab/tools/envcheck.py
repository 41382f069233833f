"""`lab env check`: build the env, hold the default stance for 200 policy steps, report what was built."""

from __future__ import annotations

import numpy as np
import torch

from trainers.env.config import EnvConfig
from trainers.env.go2_env import GO2Env


def env_check(robot_xml: str | None = None, num_envs: int = 16, terrain: str = "flat", steps: int = 200,
              seed: int = 0) -> dict:
    """Build a GO2Env and step zero actions (the default stance); return the figures `lab env check` prints."""
    cfg = EnvConfig(num_envs=num_envs, seed=seed)
    cfg.robot.xml = robot_xml
    cfg.terrain.kind = terrain
    env = GO2Env(cfg)
    zeros = torch.zeros(num_envs, env.num_actions)
    heights, dones = [], 0
    for _ in range(steps):
        _, _, done, _ = env.step(zeros)
        dones += int(done.sum())
        heights.append(float((env.qpos[:, 2] - env.terrain.height_at(env.qpos[:, :2])).mean()))
    model = env.model
    return {
        "robot_xml": env.scene.xml_path,
        "num_envs": num_envs,
        "terrain": terrain,
        "actuator": cfg.robot.actuator,
        "obs_dim": env.num_obs["policy"],
        "privileged_dim": env.num_obs["privileged"],
        "critic_dim": env.num_obs["critic"],
        "total_mass_kg": float(model.body_subtreemass[0]),
        "mean_base_height_m": float(np.mean(heights[-50:])),
        "episodes_ended": dones,
        "nan_resets": env.nan_reset_total,
        "nq": model.nq, "nv": model.nv, "nu": model.nu, "ngeom": model.ngeom, "nmesh": model.nmesh,
        "threads": env.nthread,
    }
