"""The commands `lab eval`, `lab walk-check`, `lab bench learn`. Each: its arguments, then its handler."""

from __future__ import annotations

import argparse
import json
import sys

from lab.cli.common import add_pretrained, check_writable, int_list, use_pretrained
from trainers.errors import UserInputError


def eval_arguments(p: argparse.ArgumentParser) -> None:
    add_pretrained(p)
    p.add_argument("--run", default=None, metavar="RUN_ID", help="a teacher run (see `lab runs`)")
    p.add_argument("--policy", default=None, metavar="DIR/policy.onnx", help="an exported student (sim2sim)")
    p.add_argument("--steps", type=int, default=10000, help="policy steps at 50 Hz")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="robot log to write (.parquet or .csv)")
    p.add_argument("--allow-unfinished", action="store_true",
                   help="evaluate a run that is RUNNING, FAILED or KILLED (its latest checkpoint)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="sim2sim: change the evaluation env, e.g. "
                   "env.robot.actuator=pd, env.randomization.ground_friction=0.3; the log's configuration names it")
    p.add_argument("--robot-xml", default=None, help="sim2sim: another GO2 MJCF (contacts prepared as for training)")


def eval_command(args: argparse.Namespace) -> int:
    from lab.evaluation.evaluate import evaluate_onnx, evaluate_run
    from reports.robot_log import write

    if not args.out.endswith((".parquet", ".csv")):
        raise UserInputError(f"--out {args.out!r}: use a .parquet or .csv file name")
    check_writable(args.out, "--out")  # before the rollout, not after it
    use_pretrained(args)
    if bool(args.run) == bool(args.policy):
        raise UserInputError("give --run RUN_ID (a teacher) or --policy DIR/policy.onnx (an exported student)")
    if args.run and not args.allow_unfinished:
        from lab.store import tracking

        status = tracking.get_run(args.run).info.status
        if status != "FINISHED":
            raise UserInputError(f"run {args.run} is {status}, not FINISHED; pass --allow-unfinished to evaluate "
                                 f"its latest checkpoint anyway")
    if args.steps < 1:
        raise UserInputError(f"--steps must be >= 1 (policy steps at 50 Hz), got {args.steps}")
    conditions = dict(overrides=tuple(args.set or ()), robot_xml=args.robot_xml)
    log = (evaluate_run(args.run, args.steps, args.seed, **conditions) if args.run
           else evaluate_onnx(args.policy, args.steps, args.seed, **conditions))
    write(log, args.out)
    print(f"wrote {len(log.frame)} steps of {log.meta.configuration} ({log.meta.run_id}) to {args.out}")
    from reports.command_tracking import SETTLE_S, command_tracking, describe, log_walks

    walks, falls = log_walks(log)
    print(f"speed tracking (after {SETTLE_S:.0f} s of each command): {describe(command_tracking(log))}")
    verdict = "walks" if walks else "does not walk"
    print(f"{log.meta.configuration}: {verdict} on this log (speed within 0.1 m/s, |vy| <= 0.1; {falls} falls; "
          f"the whole verdict, trot and falls over 256 robots: `lab walk-check`)")
    return 0


def walk_check_arguments(p: argparse.ArgumentParser) -> None:
    from lab.config.schema import INFO_PROTOCOL_ROBOTS

    add_pretrained(p)
    p.add_argument("--run", metavar="RUN_ID", help="a teacher run of `lab train`: its checkpoints")
    p.add_argument("--policy", metavar="DIR/policy.onnx", help="an exported student (`lab export`), run from "
                   "observations only through onnxruntime")
    p.add_argument("--every", type=int, default=1, help="check every K-th checkpoint (the last and the selected one always)")
    p.add_argument("--eval-steps", type=int, default=1500, help="protocol steps per checkpoint (50 Hz)")
    p.add_argument("--gait-envs", type=int, default=256, help="robots of the gait and falls rollout (250 steps)")
    p.add_argument("--protocol-robots", type=int, default=INFO_PROTOCOL_ROBOTS, help="also run the protocol on this many robots at once "
                   "and show their speed (mean, range, share within 0.1 m/s) beside the one-robot verdict; 0: off")
    p.add_argument("--seed", default="0", help="evaluation seed, or seeds as 0,1,2 (walks = walks at every one)")
    p.add_argument("--json", action="store_true", help="print every checkpoint's figures as one JSON line on stdout (the readable lines go to stderr)")


def walk_check_command(args: argparse.Namespace) -> int:
    from lab.evaluation.walk_check import describe, first_walking_at_every_seed, walk_check_seeds

    if args.every < 1 or args.eval_steps < 100 or args.gait_envs < 1 or args.protocol_robots < 0:
        raise UserInputError("--every and --gait-envs must be >= 1, --protocol-robots >= 0 and --eval-steps >= 100 "
                             "(2 s at 50 Hz)")
    seeds = int_list(args.seed, "--seed")
    human = sys.stderr if args.json else sys.stdout  # with --json, stdout carries the JSON alone
    use_pretrained(args)
    if bool(args.run) == bool(args.policy):
        raise UserInputError("give --run RUN_ID (a teacher's checkpoints) or --policy DIR/policy.onnx (an exported student)")
    if args.policy:
        from lab.evaluation.falls_rate import describe_fall_times, describe_pooled_falls, pooled_falls_rate
        from trainers.eval.gait import EARLY_FALL_S
        from lab.evaluation.walk_check import MAX_FALLS_PER_MINUTE, describe_paper_gait, walk_check_onnx

        rows = walk_check_onnx(args.policy, seeds, lambda row: print(describe(row), file=human, flush=True),
                               eval_steps=args.eval_steps, gait_envs=args.gait_envs)
        walked = [str(r["seed"]) for r in rows if r["walks"]]
        print(f"{args.policy}: walks at {len(walked)} of {len(rows)} eval seeds ({','.join(walked) or 'none'} of "
              f"{','.join(map(str, seeds))}): {'walks' if len(walked) == len(rows) else 'does not walk'}", file=human)
        print(describe_paper_gait(rows), file=human)
        pooled = pooled_falls_rate([r["gait"] for r in rows])
        if pooled is not None:
            print(describe_pooled_falls(pooled, len(rows), MAX_FALLS_PER_MINUTE), file=human)
        print(describe_fall_times([t for r in rows for t in r.get("fall_seconds", [])], EARLY_FALL_S), file=human)
        if args.json:
            print(json.dumps(rows))
        return 0
    rows = walk_check_seeds(args.run, args.every, seeds, lambda row: print(describe(row), file=human, flush=True),
                            eval_steps=args.eval_steps, gait_envs=args.gait_envs, protocol_robots=args.protocol_robots)
    first = first_walking_at_every_seed(rows)
    at = f" at eval seeds {','.join(map(str, seeds))}" if len(seeds) > 1 else ""
    print(f"first walking checkpoint{at}: iteration {first['iteration']}, {first['minutes']} min, "
          f"{first['env_steps'] / 1e6:.2f} M env steps" if first else f"no checkpoint walks{at}", file=human)
    if args.json:
        print(json.dumps(rows))
    return 0


def bench_learn_arguments(p: argparse.ArgumentParser) -> None:
    from lab.config.schema import INFO_PROTOCOL_ROBOTS

    p.add_argument("--profile", default="cpu")
    p.add_argument("--configs", nargs="+", default=["baseline", "no_aux", "with_aux"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threshold", type=float, default=0.8)
    p.add_argument("--runs", nargs="+", metavar="RUN_ID", help="measure finished runs instead of training")
    p.add_argument("--every", type=int, default=1, help="walk-check every K-th checkpoint (the last always; model_0, saved after the first update, only at K=1)")
    p.add_argument("--eval-seeds", default="0", help="walk-check at these evaluation seeds, e.g. 0,1,2 (walks = at every one)")
    p.add_argument("--protocol-robots", type=int, default=INFO_PROTOCOL_ROBOTS, help="also run the protocol on this "
                   "many robots per checked checkpoint and seed (as `lab walk-check --protocol-robots`); 0: off")


def bench_learn_command(args: argparse.Namespace) -> int:
    from lab.tools.bench_learn import bench_learn, measure

    if args.every < 1 or args.protocol_robots < 0:
        raise UserInputError("--every must be >= 1 and --protocol-robots >= 0")
    seeds = int_list(args.eval_seeds, "--eval-seeds")
    results = ([measure(r, args.threshold, args.every, seeds, args.protocol_robots) for r in args.runs] if args.runs
               else bench_learn(args.profile, args.configs, args.seed, args.threshold, args.every, seeds,
                                args.protocol_robots))
    for r in results:
        print(json.dumps(r))
    return 0
