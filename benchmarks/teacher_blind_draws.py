"""How much a teacher's start-up needs its privileged draws: the falls rollout of `lab walk-check` with the
teacher's privileged input as it is, and with the randomization draws in it replaced by their mean over the
robots (COM displacement, friction, restitution, motor strength: what a student cannot read from a window
that holds one spawn observation); the robot's state in it (base velocity, contacts, forces, terrain heights)
is kept. Each variant: the robots that fell (a termination that is not a time-out), first falls by seconds
since the spawn, and falls a robot-minute (the verdict's figure; its limit is 0.1).

If the teacher with blind draws falls as the students do (0.1-0.4 a robot-minute, 1-2 s after the spawn), the
draws decide its start-up and no history at the spawn can give them; if it does not, the students' start-up
falls are their estimate of the state, which the history can carry.
Run: `python benchmarks/teacher_blind_draws.py RUN_ID [--seed 0] [--envs 256] [--steps 250] [--each]`
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from lab.evaluation.evaluate import PROTOCOL
from lab.evaluation.policies import load_policy
from trainers.env.observations import PRIVILEGED_LAYOUT
from trainers.errors import UserInputError
from trainers.host import to_host

DRAWS = ("com_displacement", "friction", "restitution", "motor_strength")  # privileged slices a draw fixes
FALL_AGE_BINS_S = (0.0, 1.0, 2.0, 5.0, float("inf"))


def draw_columns(draws: tuple[str, ...] = DRAWS) -> list[int]:
    """Indices of ``draws`` in the privileged vector (trainers/env/observations.py's layout)."""
    cols, start = [], 0
    for name, n in PRIVILEGED_LAYOUT:
        if name in draws:
            cols += list(range(start, start + n))
        start += n
    return cols


def rollout(run_id: str, seed: int, envs: int, steps: int, blind: tuple[str, ...]) -> dict:
    """The verdict's falls rollout (env seed ``seed + 1``, a stand, the protocol's commands) of the teacher,
    the draws ``blind`` (none: as drawn) replaced by the robots' mean at the spawn."""
    env, _, _, runner = load_policy(run_id, envs, (f"env.seed={seed + 1}", *PROTOCOL))
    env.finish_curriculum()
    actor = runner.alg.get_policy()
    cols = torch.as_tensor(draw_columns(blind), dtype=torch.long)
    obs = env.get_observations()
    mean = obs["privileged"][:, cols].mean(0)
    age = np.zeros(envs, dtype=int)
    fell_at = []
    falls = 0
    with torch.inference_mode():
        for _ in range(steps):
            priv = obs["privileged"]
            if blind:
                priv = priv.clone()
                priv[:, cols] = mean
            latent = actor.encode(priv)
            x = torch.cat([actor.obs_normalizer(obs["policy"]), latent], dim=-1)
            out = actor.mlp(x)[..., :actor.num_action_params]
            action = actor.distribution.deterministic_output(out) if actor.distribution is not None else out
            obs, _, dones, extras = env.step(action)
            age += 1
            terminated = to_host(dones & ~extras["time_outs"]).astype(bool)
            falls += int(terminated.sum())
            fell_at += list(age[terminated] * env.dt)
            age[to_host(dones).astype(bool)] = 0
    minutes = envs * steps * env.dt / 60
    return {"falls": falls, "per_minute": falls / minutes, "ages_s": sorted(fell_at)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_id", help="a teacher run")
    ap.add_argument("--seed", type=int, default=0, help="evaluation seed (the rollout's env seed is seed + 1)")
    ap.add_argument("--envs", type=int, default=256)
    ap.add_argument("--steps", type=int, default=250)
    ap.add_argument("--each", action="store_true", help="also blind each draw alone")
    args = ap.parse_args()
    variants = [(), DRAWS] + ([(d,) for d in DRAWS] if args.each else [])
    try:
        for blind in variants:
            r = rollout(args.run_id, args.seed, args.envs, args.steps, blind)
            counts = np.histogram(r["ages_s"], bins=FALL_AGE_BINS_S)[0]
            bins = ", ".join(f"{a:g}-{b:g} s: {n}" for a, b, n in zip(FALL_AGE_BINS_S[:-1], FALL_AGE_BINS_S[1:], counts))
            print(f"{'blinded: ' + ', '.join(blind) if blind else 'draws as drawn'}: {r['falls']} falls of {args.envs} robots, "
                  f"{r['per_minute']:.2f} a robot-minute; by seconds since spawn {bins}", flush=True)
    except UserInputError as exc:
        sys.exit(f"error: {exc}")


if __name__ == "__main__":
    main()
