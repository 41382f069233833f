"""Where one training iteration's time goes: physics, actuator model, policy inference, env math, PPO update.

Builds the training of ``lab train`` (configuration, profile, ``--set`` overrides; no MLflow run), runs one
warm-up iteration, then times ``--iterations`` more with wall-clock timers around each part, and profiles one
PPO update with torch's profiler (its top operators by own CPU time). The parts of an iteration:
- physics: ``Batch.step`` of each shard (on the shard's own thread, so the shards' sums overlap in wall time);
- actuator: the actuator model of each shard (inside the shards' decimation loops);
- substeps wall: the decimation loop of all shards together (physics + actuator, wall time);
- env math: the rest of ``env.step`` (observations, rewards, terminations, resets);
- act: the policy's (and critic's) forward for the actions of every step;
- update: rsl-rl's PPO update (all epochs and mini-batches).
Run it on a quiet machine: `python benchmarks/iteration_breakdown.py [--config with_aux] [--profile cpu]
[--iterations 2] [--set key=value ...]`. Batch backend only.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import time

import torch

from lab.config.presets import resolve
from lab.config.rsl import to_rsl_rl
from lab.tools.timers import Timers
from trainers.env.go2_env import GO2Env
from trainers.errors import UserInputError
from trainers.ppo.runner import IDHRunner


class _TimedBatch:
    """A shard's Batch whose ``step`` is timed; everything else is the Batch's own."""

    def __init__(self, batch, timers: Timers, name: str) -> None:
        self._batch = batch
        self.step = timers.wrap(batch.step, name)

    def __getattr__(self, name: str):
        return getattr(self._batch, name)


def instrument(env: GO2Env, alg, timers: Timers) -> None:
    """Put the timers around the parts of an iteration (see the module doc)."""
    if not hasattr(env.sim, "batches"):
        raise UserInputError("iteration_breakdown times the batch backend's shards; use env.backend=batch")
    for k, batch in enumerate(env.sim.batches):
        env.sim.batches[k] = _TimedBatch(batch, timers, f"physics shard {k}")
    for k, actuator in enumerate(env.actuators):
        actuator.torque = timers.wrap(actuator.torque, f"actuator shard {k}")
    env.sim.parallel = timers.wrap(env.sim.parallel, "substeps wall")
    env.step = timers.wrap(env.step, "env step")
    alg.act = timers.wrap(alg.act, "act")
    alg.update = timers.wrap(alg.update, "update")


def profile_update(alg, top: int) -> list[dict]:
    """Run ``alg.update`` once under torch's profiler; its ``top`` operators by own CPU time."""
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
        alg.update()
    events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    total = sum(e.self_cpu_time_total for e in events) or 1.0
    return [{"op": e.key, "share": round(e.self_cpu_time_total / total, 3), "calls": e.count,
             "self_s": round(e.self_cpu_time_total / 1e6, 3)} for e in events[:top]]


def breakdown(config: str, profile: str, overrides: list[str], iterations: int, top: int) -> dict:
    """Seconds per iteration of each part (and calls per iteration), the iteration's wall time, and the
    update's top operators."""
    cfg = resolve(config, profile, 0, overrides)
    torch.set_num_threads(cfg.run.collect_threads)
    env = GO2Env(cfg.env)
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints model summaries and its own log lines
        runner = IDHRunner(env, to_rsl_rl(cfg), log_dir=None, device=cfg.run.device)
        runner.learn(1)  # warm-up: first-call allocations, the first reset
    timers = Timers()
    instrument(env, runner.alg, timers)
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        runner.learn(iterations)
    wall = (time.perf_counter() - start) / iterations
    per_it = {name: s / iterations for name, s in timers.seconds.items()}
    per_it["env math"] = per_it["env step"] - per_it["substeps wall"]
    calls = {k: n / iterations for k, n in sorted(timers.calls.items())}  # before the profiled extra update
    ops = profile_update(runner.alg, top)  # an extra update on the last rollout: its operators, not its time
    return {"config": config, "profile": profile, "overrides": overrides, "num_envs": cfg.env.num_envs,
            "threads": {"collect": cfg.run.collect_threads, "update": cfg.run.update_threads},
            "iteration_s": round(wall, 3), "parts_s": {k: round(v, 3) for k, v in sorted(per_it.items())},
            "calls_per_iteration": calls,
            "update_top_ops": ops}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="with_aux")
    parser.add_argument("--profile", default="cpu")
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--top", type=int, default=8, help="operators of the profiled update to show")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    if args.iterations < 1:
        print("error: --iterations must be >= 1", file=sys.stderr)
        return 2
    try:
        result = breakdown(args.config, args.profile, args.overrides, args.iterations, args.top)
    except UserInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
