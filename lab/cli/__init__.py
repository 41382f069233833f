"""The `lab` command line: one table of commands, each a thin layer over a public function.

Each command's arguments and handler sit together in the module of its room (``lab/cli/<room>.py``), the
table below names them. Bad input (config, files, robot models) ends with one line on stderr,
`error: ...`, and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass

from lab.cli import evaluation, replay, reporting, store, sweeps, tools, training
from lab.cli.common import config_arguments, quiet_third_party
from trainers.errors import UserInputError


@dataclass(frozen=True)
class Command:
    path: tuple[str, ...]
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


COMMANDS: tuple[Command, ...] = (
    Command(("train",), "train a teacher (PPO + ID head) as one MLflow run",
            training.train_arguments, training.train_command),
    Command(("sweep",), "run or resume an Optuna study (`lab sweep status` for its table)",
            sweeps.sweep_arguments, sweeps.sweep_command),
    Command(("replay",), "record rollouts (or a robot log) as a Rerun recording: robots in 3D and their signals",
            replay.replay_arguments, replay.replay_command),
    Command(("demo",), "train the three configurations briefly, evaluate them, write the report bundle",
            training.demo_arguments, training.demo_command),
    Command(("runs",), "list trainings: config, seed, profile, status, iterations, tracking reward",
            store.runs_arguments, store.runs_command),
    Command(("adapt",), "store a teacher's adaptation to a ramped-in COM once, for every `lab distill` of it",
            training.adapt_arguments, training.adapt_command),
    Command(("distill",), "train a student (TCN history encoder) from a teacher by online DAgger",
            training.distill_arguments, training.distill_command),
    Command(("export",), "export a student (no ID head) as ONNX with its metadata",
            training.export_arguments, training.export_command),
    Command(("eval",), "roll a trained policy out under the paper's command protocol; write a robot log",
            evaluation.eval_arguments, evaluation.eval_command),
    Command(("import-log",), "convert a real GO2 log (Unitree SDK low-level state) into the robot-log schema",
            reporting.import_log_arguments, reporting.import_log_command),
    Command(("report",), "the paper's tables and figures from runs and robot logs (--table, --figure, --all)",
            reporting.report_arguments, reporting.report_command),
    Command(("results", "export"), "write runs (config, metrics, policy, walk-check, robot logs) as files + manifest",
            store.results_export_arguments, store.results_export_command),
    Command(("results", "import"), "restore a results folder's runs into the MLflow store (checked; idempotent)",
            store.results_import_arguments, store.results_import_command),
    Command(("config", "show"), "print the resolved config (every --set key is a path in it)",
            config_arguments, training.config_show_command),
    Command(("env", "check"), "build the env, hold the default stance, print dims, mass, base height",
            tools.env_check_arguments, tools.env_check_command),
    Command(("bench", "env"), "full env step vs raw MuJoCo physics throughput (last line: JSON)",
            tools.bench_env_arguments, tools.bench_env_command),
    Command(("bench", "learn"), "train each configuration once; minutes and env steps to walking (walk-check)",
            evaluation.bench_learn_arguments, evaluation.bench_learn_command),
    Command(("walk-check",), "does a teacher walk? speed on the protocol, trot and falls at every checkpoint",
            evaluation.walk_check_arguments, evaluation.walk_check_command),
    Command(("actuator", "generate"), "write actuator logs from the reference actuator plant",
            training.actuator_generate_arguments, training.actuator_generate_command),
    Command(("actuator", "fit"), "fit the actuator network to a log; report per-joint RMSE and R^2",
            training.actuator_fit_arguments, training.actuator_fit_command),
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lab", description="Intrinsic Dynamics Head experiment toolkit")
    groups: dict[tuple[str, ...], argparse._SubParsersAction] = {(): parser.add_subparsers(dest="cmd0", required=True)}
    parsers: dict[tuple[str, ...], argparse.ArgumentParser] = {}
    for cmd in COMMANDS:
        for depth in range(1, len(cmd.path) + 1):
            prefix = cmd.path[:depth]
            if prefix in parsers:
                continue
            is_leaf = depth == len(cmd.path)
            sub = groups[prefix[:-1]].add_parser(prefix[-1], help=cmd.help if is_leaf else None)
            parsers[prefix] = sub
            if is_leaf:
                cmd.arguments(sub)
                sub.set_defaults(_run=cmd.run)
            else:
                groups[prefix] = sub.add_subparsers(dest=f"cmd{depth}", required=True)
    return parser


def main(argv: list[str] | None = None) -> int:
    quiet_third_party()
    args = build_parser().parse_args(argv)
    try:
        return args._run(args)
    except UserInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
