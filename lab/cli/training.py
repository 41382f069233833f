"""The commands `lab train`, `lab config show`, `lab adapt`, `lab distill`, `lab export`, `lab demo`, `lab actuator
generate|fit`. Each: its arguments, then its handler.
"""

from __future__ import annotations

import argparse
import os
import sys

from lab.cli.common import config_arguments
from trainers.errors import UserInputError


def train_arguments(p: argparse.ArgumentParser) -> None:
    config_arguments(p)
    p.add_argument("--resume", metavar="RUN_ID", default=None, help="continue a killed run from its last checkpoint")
    p.add_argument("--device", default=None, help="cpu or cuda[:N] for the whole run: policy and PPO (run.device), "
                   "and the physics with --set env.backend=warp (env.warp.device); default cpu")
    p.add_argument("--adapt", action="store_true", help="then store the teacher's adaptation for `lab distill`'s "
                   "defaults (lab adapt --teacher RUN), so that its students pay DAgger alone")


def train_command(args: argparse.Namespace) -> int:
    import torch

    from lab.config.presets import resolve
    from lab.training.train import train
    from trainers.ppo.idh_ppo import TrainingDivergedError

    if args.resume and (args.set or args.robot_xml or args.device):
        raise UserInputError("--resume continues a run with its recorded config; drop --set/--robot-xml/--device")
    overrides = list(args.set or [])
    if args.device:  # the whole run: policy and PPO, and the physics when env.backend=warp
        overrides += [f"run.device={args.device}", f"env.warp.device={args.device}"]
    cfg = None if args.resume else resolve(args.config, args.profile, args.seed, overrides, args.robot_xml)
    threads = torch.get_num_threads()  # the training leaves torch at its run.collect_threads
    try:
        run_id = train(cfg, resume=args.resume)
    except TrainingDivergedError as exc:
        print(f"error: {exc}; the MLflow run is marked FAILED", file=sys.stderr)
        return 3
    print(f"finished run {run_id}")
    if args.adapt:
        from lab.training.distill import adapt
        from lab.training.heartbeat import console_heartbeat
        from trainers.student.dagger import DaggerConfig

        # at the thread count this process started with, as a `lab distill` process has it: part of the stored key
        torch.set_num_threads(threads)
        adaptation, _ = adapt(run_id, DaggerConfig(), beat=console_heartbeat())
        print(f"adaptation run {adaptation} (lab distill --teacher {run_id} loads it)")
    return 0


def config_show_command(args: argparse.Namespace) -> int:
    from lab.config.io import to_json
    from lab.config.presets import resolve

    print(to_json(resolve(args.config, args.profile, args.seed, args.set or [], args.robot_xml)))
    return 0


def distill_arguments(p: argparse.ArgumentParser) -> None:
    from trainers.student.dagger import DaggerConfig

    p.add_argument("--teacher", required=True, metavar="RUN_ID", help="a finished teacher run")
    p.add_argument("--iterations", type=int, default=None, help="DAgger iterations (default: the config's, %d)"
                   % DaggerConfig.iterations)
    p.add_argument("--envs", type=int, default=None, help="robots collecting (default: the config's, %d)"
                   % DaggerConfig.num_envs)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="a DaggerConfig field, e.g. beta_iterations=0 learning_rate=3e-4 (trainers/student/dagger.py)")
    p.add_argument("--threads", type=int, default=0, help="torch and MuJoCo threads (0: every core)")
    p.add_argument("--adapt-again", action="store_true", help="adapt the teacher again where `lab adapt` (or an "
                   "earlier distillation) stored its adaptation for these settings; the student is the same either way")


def adapt_arguments(p: argparse.ArgumentParser) -> None:
    from lab.cli.common import add_teacher_choice

    add_teacher_choice(p)
    p.add_argument("--seed", type=int, default=0, help="the distillation seed it is for (lab distill --seed)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="a DaggerConfig field of the adaptation, e.g. adapt_iterations=60 (lab distill's --set)")
    p.add_argument("--threads", type=int, default=0, help="torch and MuJoCo threads (0: every core), as lab distill's")


def adapt_command(args: argparse.Namespace) -> int:
    from lab.cli.common import chosen_teacher
    from lab.training.distill import adapt, dagger_config
    from lab.training.heartbeat import console_heartbeat

    teacher = chosen_teacher(args)
    run_id, made = adapt(teacher, dagger_config(args.set or ()), args.seed, args.threads, console_heartbeat())
    print(f"adaptation run {run_id} of teacher {teacher}: " + ("made and stored" if made else "already stored")
          + f"; `lab distill --teacher {teacher} --seed {args.seed}` with these settings loads it")
    return 0


def distill_command(args: argparse.Namespace) -> int:
    from lab.training.distill import dagger_config, distill

    distill(args.teacher, dagger_config(args.set or (), args.iterations, args.envs), args.seed, threads=args.threads,
            reuse_adaptation=not args.adapt_again)
    return 0


def export_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, metavar="RUN_ID", help="a student run made by `lab distill`")
    p.add_argument("--out", required=True, help="folder for policy.onnx and policy.json")


def export_command(args: argparse.Namespace) -> int:
    from lab.training.export import export

    meta = export(args.run, args.out)
    print(f"wrote {os.path.join(args.out, 'policy.onnx')} and policy.json (history {meta['history_length']} x "
          f"{meta['inputs']['obs_history'][2]} -> 12 actions)")
    return 0


def demo_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", default="demo")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-steps", type=int, default=1000)


def demo_command(args: argparse.Namespace) -> int:
    from lab.tools.demo import demo

    demo(args.profile, args.seed, args.eval_steps)
    return 0


def actuator_generate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="log file to write (.parquet or .csv)")
    p.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per robot")
    p.add_argument("--envs", type=int, default=16, help="robots simulated at once")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--robot-xml", default=None)


def actuator_generate_command(args: argparse.Namespace) -> int:
    from lab.training.actuator import generate

    rows = generate(args.out, args.seconds, args.envs, args.seed, args.robot_xml)
    print(f"wrote {rows} rows to {args.out}")
    return 0


def actuator_fit_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--log", required=True, help="actuator log (.parquet or .csv; see trainers/actuator/logs.py)")
    p.add_argument("--out", required=True, help="net file to write")
    p.add_argument("--epochs", type=int, default=6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--holdout", type=float, default=0.2, help="share of each segment held out for RMSE/R^2")


def actuator_fit_command(args: argparse.Namespace) -> int:
    from lab.training.actuator import fit

    report = fit(args.log, args.out, args.epochs, args.seed, args.holdout)
    print(report.table())
    print(f"held-out samples {report.test_samples}, training samples {report.train_samples}; wrote {args.out}")
    return 0
