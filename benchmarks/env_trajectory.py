"""Record the env's trajectory under fixed actions, or compare two recordings: is a refactor of the env's math
the same env? (Issue 14's torch port was checked this way against the numpy env it replaced.)

    python benchmarks/env_trajectory.py record OUT.npz [--variant rough|flat_protocol|standing] [--backend batch|warp]
    python benchmarks/env_trajectory.py compare A.npz B.npz

A recording: 8 robots x 120 policy steps of N(0, 0.7) actions (seeded), 0.7-s episodes (24 resets), with the
curricula mid-way (iteration 150 of assistance, randomization and penalty ramps over 100-200), the total clipped
at zero and every shaping term on. Variants: ``rough`` (rough terrain, random commands, the actuator net),
``flat_protocol`` (flat, the paper's protocol commands), ``standing`` (rough, 30% standing commands resampled
every 0.3 s, PD actuator, base-only terminations). ``--backend warp`` records on MuJoCo Warp (warp's CPU device,
the GPU extra; ~1-2 min, plus warp's kernel compile into an empty ``WARP_CACHE_PATH``). ``compare`` prints, per recorded array, the largest
difference and the first step where it exceeds 1e-9, and exits 1 if the state (qpos) or the dones differ.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from trainers.env.config import EnvConfig
from trainers.env.go2_env import GO2Env
from trainers.host import to_host
from trainers.names import ENV_TERMS, UNCLIPPED_REWARD

VARIANTS = ("rough", "flat_protocol", "standing")
GROUPS = ("policy", "privileged", "critic", "tau_applied")


def variant_config(variant: str, backend: str = "batch") -> EnvConfig:
    """The env of one recording variant (module doc)."""
    cfg = EnvConfig(num_envs=8, seed=3, episode_length_s=0.7, backend=backend)
    cfg.terrain.kind = "flat" if variant == "flat_protocol" else "rough"
    if variant == "flat_protocol":
        cfg.commands.mode = "protocol"
    if variant == "standing":
        cfg.commands.standing_fraction, cfg.commands.resample_s = 0.3, 0.3
        cfg.robot.actuator, cfg.terminate_on = "pd", "base"
    c = cfg.curriculum
    c.assist_kp, c.assist_kd, c.assist_iterations = 20.0, 0.5, (100, 200)
    c.dr_scale_start, c.dr_iterations = 0.0, (100, 200)
    c.penalty_scale_start, c.penalty_iterations = 0.2, (100, 200)
    cfg.rewards.clip_total_at_zero = True
    cfg.rewards.weights = {"feet_contact_slip": -0.1, "feet_air_time": 0.5, "feet_clearance_speed": -0.2}
    return cfg


def record(variant: str, steps: int = 120, backend: str = "batch") -> dict[str, np.ndarray]:
    """Every observation group, reward, unclipped reward, done, time-out, qpos and term, (steps, 8, ...)."""
    env = GO2Env(variant_config(variant, backend))
    env.begin_iteration(150)
    actions = np.random.default_rng(1).normal(0.0, 0.7, (steps, env.num_envs, 12)).astype(np.float32)
    rec: dict[str, list] = {k: [] for k in (*GROUPS, "reward", "unclipped", "done", "time_out", "qpos", "terms")}
    for a in actions:
        obs, reward, done, extras = env.step(torch.from_numpy(a))
        for g in GROUPS:
            rec[g].append(to_host(obs[g]).copy())
        rec["reward"].append(to_host(reward).copy())
        rec["unclipped"].append(to_host(extras[UNCLIPPED_REWARD]).copy())
        rec["done"].append(to_host(done).copy())
        rec["time_out"].append(to_host(extras["time_outs"]).copy())
        rec["qpos"].append(to_host(env.qpos).copy())
        rec["terms"].append(np.stack([to_host(env.last_terms[t]) for t in ENV_TERMS], 1))
    return {k: np.stack(v) for k, v in rec.items()}


def compare(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> tuple[list[str], bool]:
    """Report lines, and whether the two trajectories are the same env (qpos and dones equal)."""
    lines = []
    for k in a:
        d = np.abs(a[k].astype(float) - b[k].astype(float)).reshape(len(a[k]), -1).max(1)
        over = np.nonzero(d > 1e-9)[0]
        first = int(over[0]) if len(over) else None
        lines.append(f"{k:12s} max |diff| {d.max():.3e}   first step over 1e-9: {first}")
    same = np.array_equal(a["qpos"], b["qpos"]) and np.array_equal(a["done"], b["done"])
    return lines, same


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out")
    r.add_argument("--variant", choices=VARIANTS, default="rough")
    r.add_argument("--backend", choices=("batch", "warp"), default="batch")
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    args = p.parse_args(argv)
    if args.cmd == "record":
        rec = record(args.variant, backend=args.backend)
        np.savez_compressed(args.out, **rec)
        print(f"{args.out}: {args.variant} on {args.backend}, {rec['done'].sum()} dones over {rec['done'].shape[0]} steps")
        return 0
    try:
        a, b = dict(np.load(args.a)), dict(np.load(args.b))
    except OSError as e:
        print(f"error: cannot read a recording ({e}); make one with `record OUT.npz`", file=sys.stderr)
        return 2
    if set(a) != set(b):
        print(f"error: {args.a} and {args.b} record different arrays; record both with this script", file=sys.stderr)
        return 2
    lines, same = compare(a, b)
    print("\n".join(lines))
    print("same env (qpos and dones equal)" if same else "DIFFERENT: qpos or dones differ")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
