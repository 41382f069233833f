"""The commands `lab env check` and `lab bench env`. Each: its arguments, then its handler."""

from __future__ import annotations

import argparse
import json

from trainers.errors import UserInputError


def env_check_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot-xml", default=None, help="GO2 MJCF (default: the model shipped in the package)")
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--terrain", choices=("flat", "rough"), default="flat")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def env_check_command(args: argparse.Namespace) -> int:
    from lab.tools.envcheck import env_check

    info = env_check(args.robot_xml, args.envs, args.terrain)
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"robot model        {info['robot_xml']}")
    print(f"envs / terrain     {info['num_envs']} / {info['terrain']}   actuator: {info['actuator']}   "
          f"threads: {info['threads']}")
    print(f"observation dims   policy {info['obs_dim']}, privileged {info['privileged_dim']}, "
          f"critic {info['critic_dim']}")
    print(f"model              nq {info['nq']}, nv {info['nv']}, nu {info['nu']}, geoms {info['ngeom']}, "
          f"meshes {info['nmesh']}")
    print(f"total mass         {info['total_mass_kg']:.4f} kg")
    print(f"mean base height   {info['mean_base_height_m']:.3f} m (default stance, last 50 of 200 steps)")
    print(f"episodes ended     {info['episodes_ended']}   NaN resets: {info['nan_resets']}")
    return 0


def bench_env_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--envs", type=int, default=1024)
    p.add_argument("--terrain", choices=("flat", "rough"), default="flat")
    p.add_argument("--seconds", type=float, default=20.0, help="measuring time (after warm-up)")
    p.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0: one per core)")
    p.add_argument("--shards", type=int, default=None, help="Batch shards, one Python thread each (default: env.shards)")
    p.add_argument("--actuator", choices=("net", "pd", "plant"), default="net")
    p.add_argument("--backend", choices=("batch", "warp"), default="batch", help="physics engine (env.backend)")
    p.add_argument("--device", default="cpu", help="warp's device with --backend warp: cpu or cuda[:N] (env.warp.device)")
    p.add_argument("--json", action="store_true", help="print only the JSON line")


def bench_env_command(args: argparse.Namespace) -> int:
    import math

    from lab.tools.bench import bench_env

    if not (math.isfinite(args.seconds) and args.seconds > 0):
        raise UserInputError(f"--seconds must be a positive number of seconds to measure, got {args.seconds}")
    if args.threads < 0 or (args.shards is not None and args.shards < 1) or args.envs < 1:
        raise UserInputError(f"--threads must be >= 0 (0: one per core), --shards and --envs >= 1; got "
                             f"{args.threads}, {args.shards}, {args.envs}")
    if args.backend == "batch" and args.device != "cpu":
        raise UserInputError(f"--device {args.device}: the batch backend steps MuJoCo on the CPU; "
                             f"use --backend warp for a GPU")
    result = bench_env(args.envs, args.terrain, args.seconds, args.threads, args.shards, args.actuator,
                       backend=args.backend, device=args.device)
    if not args.json:
        for key, value in result.items():
            print(f"{key:<28} {value}")
    print(json.dumps(result))
    return 0
