"""Who falls before learning starts: the default pose under white action noise, with domain randomization.

An untrained policy outputs a ~ N(0, init_noise_std^2) per joint and step. This rolls that out for 4 s
(200 policy steps) with the env's actuator and randomization and reports the share of robots whose
episode ended by a termination (base/thigh contact, flip), overall and split by the drawn base-COM
displacement along x, plus the mean base height of the last second. One table row per setting:
joint damping (None = the MJCF's 2 N m s/rad, or 0), COM range, action noise.

Run: `python benchmarks/stand_probe.py [--envs 256]` (about 15 s a row on 2 cores).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from trainers.env.config import EnvConfig
from trainers.env.go2_env import GO2Env

SETTINGS = [  # (joint damping, +-COM displacement [m], action noise std)
    (None, 0.15, 1.0), (0.0, 0.15, 1.0), (0.0, 0.0, 1.0), (0.0, 0.15, 0.5), (0.0, 0.0, 0.5),
    (None, 0.15, 0.0), (0.0, 0.15, 0.0),
]


def probe(damping: float | None, com: float, noise: float, envs: int = 256, steps: int = 200,
          seed: int = 1) -> dict:
    """Roll out a = noise * N(0, 1) and measure terminations; see module doc."""
    cfg = EnvConfig(num_envs=envs, seed=seed)
    cfg.robot.joint_damping = damping
    cfg.randomization.com_displacement = (-com, com)
    env = GO2Env(cfg)
    com_x = env.randomizer.com_displacement[:, 0].numpy().copy()
    rng = np.random.default_rng(seed)
    ended = np.zeros(envs, dtype=bool)
    heights = []
    for _ in range(steps):
        a = torch.from_numpy((noise * rng.standard_normal((envs, 12))).astype(np.float32))
        _, _, done, extras = env.step(a)
        ended |= (done & ~extras["time_outs"]).numpy()
        heights.append(env.qpos[:, 2].numpy().copy())
    small, large = np.abs(com_x) < 0.05, np.abs(com_x) > 0.10
    return {"terminated": float(ended.mean()),
            "terminated_com_x_below_5cm": float(ended[small].mean()) if small.any() else None,
            "terminated_com_x_above_10cm": float(ended[large].mean()) if large.any() else None,
            "base_height_last_s": float(np.mean(heights[-int(1 / env.dt):]))}


def _share(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, default=256)
    args = ap.parse_args()
    print("| joint damping | COM +- | action noise | terminated in 4 s | with abs(com_x) < 5 cm | > 10 cm "
          "| base height [m] |")
    print("|---|---|---|---|---|---|---|")
    for damping, com, noise in SETTINGS:
        r = probe(damping, com, noise, args.envs)
        print(f"| {'MJCF (2)' if damping is None else damping} | {com} | {noise} | {r['terminated']:.2f} | "
              f"{_share(r['terminated_com_x_below_5cm'])} | {_share(r['terminated_com_x_above_10cm'])} | "
              f"{r['base_height_last_s']:.3f} |", flush=True)


if __name__ == "__main__":
    main()
