"""Which robots fall in `lab walk-check`'s falls rollout, when, and under which randomization draws.

Rolls a run's checkpoint out exactly as the verdict's gait and falls rollout does (``lab.evaluation.walk_check``:
``--envs`` robots at env seed ``seed + 1`` from a stand, the protocol's commands, or with ``--commands
training`` the run's own), records each robot's first fall (a termination that is not a time-out: policy step,
seconds since its spawn, the command then) and compares the draws of the robots that fell with the rest:
per draw the mean of each group and the point-biserial correlation r with falling (a robot's draws are
those of its first episode: a fall redraws them).
An exported student (``--policy DIR/policy.onnx``, run from observations only as `lab walk-check --policy`
runs it) is rolled out the same way under its teacher's config.
Run: `python benchmarks/falls_breakdown.py (RUN_ID [--checkpoint model_319.pt] | --policy DIR/policy.onnx)
[--seed 0] [--envs 256] [--steps 250] [--commands protocol|training] [--json]`
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np
import torch

from lab.evaluation.evaluate import PROTOCOL

FALL_AGE_BINS_S = (0.0, 1.0, 2.0, 5.0, float("inf"))  # start-up falls (< 1-2 s) against falls while walking
from lab.evaluation.policies import load_policy
from trainers.errors import UserInputError
from trainers.host import to_host


def draws_of(env) -> dict[str, np.ndarray]:
    """Per-robot scalars of the randomizer's current draws: COM x/y/z, motor strength min and mean, the
    largest |motor offset|, foot friction and restitution."""
    r = env.randomizer
    com, strength, offset = (to_host(x).copy() for x in (r.com_displacement, r.motor_strength, r.motor_offset))
    return {"com_x": com[:, 0], "com_y": com[:, 1], "com_z": com[:, 2], "strength_min": strength.min(1),
            "strength_mean": strength.mean(1), "offset_max_abs": np.abs(offset).max(1),
            "friction": to_host(r.friction).copy(), "restitution": to_host(r.restitution).copy()}


def rollout(run_id: str | None, checkpoint: str | None, seed: int, envs: int, steps: int, commands: str,
            policy_path: str | None = None) -> dict:
    """Per robot: first fall step (-1: none), command at that step, draws at the start; ``falls``: every
    fall of the rollout (what the verdict counts). ``policy_path``: an exported student instead of a run."""
    overrides = (f"env.seed={seed + 1}", *(PROTOCOL if commands == "protocol" else ()))
    if policy_path is not None:
        from lab.evaluation.evaluate import onnx_student
        from lab.evaluation.walk_check import env_for_check

        cfg, _, policy_for = onnx_student(policy_path)
        env = env_for_check(cfg, envs, seed + 1, PROTOCOL if commands == "protocol" else ())
        policy = policy_for(env)
    else:
        env, policy, cfg, _ = load_policy(run_id, envs, overrides, checkpoint)
    env.finish_curriculum()  # as measure_gait: the end state, every robot from a stand
    draws = draws_of(env)
    fell_at, falls = np.full(envs, -1), 0
    command = np.zeros((envs, 3))
    obs = env.get_observations()
    with torch.inference_mode():
        for t in range(steps):
            cmd = to_host(env.commands.commands).copy()
            obs, _, dones, extras = env.step(policy(obs))
            terminated = to_host(dones & ~extras["time_outs"]).astype(bool)
            falls += int(terminated.sum())
            fell = terminated & (fell_at < 0)
            fell_at[fell], command[fell] = t, cmd[fell]
    return {"fell_at": fell_at, "falls": falls, "command": command, "draws": draws, "dt": env.dt,
            "config": cfg.run.config}


def summarize(out: dict) -> dict:
    fell = out["fell_at"] >= 0
    rows = {}
    for name, x in out["draws"].items():
        r = float(np.corrcoef(x, fell.astype(float))[0, 1]) if 0 < fell.sum() < len(fell) else float("nan")
        rows[name] = {"fell_mean": float(x[fell].mean()) if fell.any() else float("nan"),
                      "rest_mean": float(x[~fell].mean()), "r": r}
    times = out["fell_at"][fell] * out["dt"]
    return {"robots": int(len(fell)), "fell": int(fell.sum()), "dt": out["dt"], "fall_times_s": sorted(round(float(t), 2) for t in times),
            "commands_at_fall": [[round(float(c), 2) for c in row] for row in out["command"][fell]], "draws": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_id", nargs="?", default=None, help="a teacher run (or give --policy)")
    ap.add_argument("--policy", default=None, metavar="DIR/policy.onnx", help="an exported student (`lab export`)")
    ap.add_argument("--checkpoint", default=None, help="a model_<it>.pt file name in the run's folder (default: the run's policy)")
    ap.add_argument("--seed", type=int, default=0, help="evaluation seed (the rollout's env seed is seed + 1)")
    ap.add_argument("--envs", type=int, default=256)
    ap.add_argument("--steps", type=int, default=250)
    ap.add_argument("--commands", choices=("protocol", "training"), default="protocol")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    try:
        if (args.run_id is None) == (args.policy is None) or (args.policy and args.checkpoint):
            raise UserInputError("give a RUN_ID (with --checkpoint, optionally) or --policy DIR/policy.onnx")
        checkpoint = None
        if args.checkpoint:
            from lab.store.run_record import load_run_config

            checkpoint = os.path.join(load_run_config(args.run_id)[1], args.checkpoint)
            if not os.path.isfile(checkpoint):
                raise UserInputError(f"--checkpoint {args.checkpoint}: no such file in the run's folder")
        s = summarize(rollout(args.run_id, checkpoint, args.seed, args.envs, args.steps, args.commands, args.policy))
    except UserInputError as exc:
        sys.exit(f"error: {exc}")
    if args.json:
        print(json.dumps(s))
        return
    minutes = s["robots"] * args.steps * s["dt"] / 60
    print(f"{s['fell']} of {s['robots']} robots fell ({s['fell'] / minutes:.2f} first falls a robot-minute); "
          f"at {s['fall_times_s']} s")
    if s["fell"]:
        counts = np.histogram(s["fall_times_s"], bins=FALL_AGE_BINS_S)[0]
        print("  first falls by seconds since spawn: " + ", ".join(
            f"{a:g}-{b:g} s: {n}" for a, b, n in zip(FALL_AGE_BINS_S[:-1], FALL_AGE_BINS_S[1:], counts)))
    for name, d in s["draws"].items():
        print(f"  {name:<15} fell {d['fell_mean']:+.3f}  rest {d['rest_mean']:+.3f}  r {d['r']:+.2f}")


if __name__ == "__main__":
    main()
