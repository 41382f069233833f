"""Where a trained teacher's contact-point slip comes from: binned by contact force, restitution and friction.

Rolls the run's last checkpoint out like `lab walk-check`'s gait rollout (actuator model alone, the paper's
full randomization ranges, the run's training commands) and bins every foot-in-contact sample's slip by
the foot's contact force and by its robot's restitution and friction draws.
Run: `python benchmarks/slip_breakdown.py RUN_ID [--envs 256] [--steps 250] [--seed 1] [--set KEY=VALUE ...]`
(``--set`` overrides the run's config for the rollout, e.g. env.randomization.material_combine=foot).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from lab.evaluation.policies import load_policy
from trainers.env.rewards import contact_point_slip
from trainers.errors import UserInputError
from trainers.host import to_host

FORCE_BINS_N = ((0, 20), (20, 50), (50, 100), (100, np.inf))
RESTITUTION_BINS = ((0.0, 0.1), (0.1, 0.2), (0.2, 0.3), (0.3, 0.41))
FRICTION_BINS = ((0.0, 0.4), (0.4, 0.8), (0.8, 1.5), (1.5, 3.0), (3.0, 4.6))


def rollout(run_id: str, envs: int, steps: int, seed: int, overrides: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Per foot-in-contact sample: slip [m/s], contact force [N], restitution and friction of its robot's
    foot material (the draws)."""
    env, policy, _, _ = load_policy(run_id, envs, (f"env.seed={seed}", *overrides))
    env.finish_curriculum()
    obs = env.get_observations()
    out: dict[str, list] = {"slip": [], "force": [], "restitution": [], "friction": []}
    with torch.inference_mode():
        for _ in range(steps):
            obs, _, _, _ = env.step(policy(obs))
            kin = env._kinematics()
            c = kin["foot_contact"]  # (N, 4)
            out["slip"].append(to_host(contact_point_slip(kin["foot_vel"], kin["foot_angvel"], env.foot_radius)[c]))
            out["force"].append(to_host(torch.linalg.vector_norm(kin["foot_force"], dim=2)[c]))
            out["restitution"].append(to_host(env.randomizer.restitution[:, None].expand(c.shape)[c]))
            out["friction"].append(to_host(env.randomizer.friction[:, None].expand(c.shape)[c]))
    return {k: np.concatenate(v) for k, v in out.items()}


def table(samples: dict[str, np.ndarray], key: str, bins) -> list[str]:
    """One line per bin: share of contact samples and their mean slip."""
    lines = []
    for lo, hi in bins:
        m = (samples[key] >= lo) & (samples[key] < hi)
        slip = samples["slip"][m].mean() if m.any() else float("nan")
        lines.append(f"  {key} {lo:g}-{hi:g}: share {m.mean():.2f}, slip {slip:.3f} m/s")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("run_id")
    ap.add_argument("--envs", type=int, default=256)
    ap.add_argument("--steps", type=int, default=250)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    try:
        s = rollout(args.run_id, args.envs, args.steps, args.seed, tuple(args.set))
    except UserInputError as exc:  # an unknown run, a bad --set: one line, like the lab commands
        sys.exit(f"error: {exc}")
    print(f"{len(s['slip'])} contact samples, mean slip {s['slip'].mean():.3f} m/s")
    for key, bins in (("force", FORCE_BINS_N), ("restitution", RESTITUTION_BINS), ("friction", FRICTION_BINS)):
        print("\n".join(table(s, key, bins)))
    grippy = s["friction"] > 0.8
    print("restitution bins, friction > 0.8 only:")
    print("\n".join(table({k: v[grippy] for k, v in s.items()}, "restitution", RESTITUTION_BINS)))


if __name__ == "__main__":
    main()
