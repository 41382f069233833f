"""What several commands share: pretrained-policy flags, seed lists, the config flags."""

from __future__ import annotations

import argparse
import os

from lab.config.presets import CONFIGURATIONS, PROFILES  # the names the help lists (one home: the tables)
from trainers.errors import UserInputError


def quiet_third_party() -> None:
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")


def int_list(text: str, flag: str) -> tuple[int, ...]:
    """'0' or '0,1,2' -> (0,) or (0, 1, 2); anything else is a one-line error."""
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise UserInputError(f"{flag} takes integers separated by commas (e.g. 0,1,2), got {text!r}") from None
    if len(set(values)) != len(values):
        raise UserInputError(f"{flag} lists a seed twice: {text!r}")
    return values


def check_writable(path: str, flag: str) -> None:
    """One line, before any work, when a file cannot be written at ``path``: its folder is missing, it is a folder,
    or a file cannot be made there (tried, then removed: permission bits do not stop root)."""
    import tempfile

    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UserInputError(f"{flag} {path!r}: folder {folder} does not exist; create it or choose another")
    if os.path.isdir(path):
        raise UserInputError(f"{flag} {path!r} is a folder; give a file name")
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".idh-write-check-"):
            pass
    except OSError as exc:
        raise UserInputError(f"{flag} {path!r}: cannot write in {folder} ({exc.strerror}); choose another "
                             f"place") from None


def use_pretrained(args: argparse.Namespace) -> None:
    """``--pretrained NAME [--student]`` (lab/store/pretrained.py) as the --run (or --policy) it stands for."""
    if not args.pretrained:
        if args.student:
            raise UserInputError("--student goes with --pretrained NAME")
        return
    from lab.results.pretrained import pretrained

    if args.run or args.policy:
        raise UserInputError("--pretrained names the policy: leave out --run and --policy")
    if args.student:
        args.policy = pretrained(args.pretrained, student=True)
    else:
        args.run = pretrained(args.pretrained)


def add_pretrained(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pretrained", default=None, metavar="NAME", help="a policy shipped with the package "
                   "(baseline, no_aux, with_aux: seed 0 of the cpu profile), imported into the store on first use")
    p.add_argument("--student", action="store_true", help="with --pretrained: its distilled, exported student")


def add_teacher_choice(p: argparse.ArgumentParser) -> None:
    """``--teacher RUN`` or ``--pretrained NAME``, one of them required (the distillation benchmarks')."""
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--teacher", help="a finished teacher run")
    who.add_argument("--pretrained", help="a shipped teacher (lab/pretrained/NAME)")


def chosen_teacher(args: argparse.Namespace) -> str:
    """The teacher run of ``add_teacher_choice``'s flags: --teacher's, or the shipped --pretrained one's (imported
    into the store on first use)."""
    if args.pretrained:
        from lab.results.pretrained import pretrained

        return pretrained(args.pretrained)
    return args.teacher


def config_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default="with_aux", help=" | ".join(CONFIGURATIONS))
    p.add_argument("--profile", default="cpu", help=" | ".join(PROFILES) + " (docs/training.md, profiles)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override, e.g. ppo.learning_rate=5e-4")
    p.add_argument("--robot-xml", default=None, help="GO2 MJCF (config robot.xml)")
