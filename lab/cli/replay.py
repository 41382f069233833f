"""The commands `lab replay`. Each: its arguments, then its handler."""

from __future__ import annotations

import argparse
import json

from lab.cli.common import add_pretrained
from trainers.errors import UserInputError


def replay_arguments(p: argparse.ArgumentParser) -> None:
    add_pretrained(p)
    p.add_argument("--run", action="append", metavar="RUN_ID", help="a training run; twice to compare side by side")
    p.add_argument("--log", default=None, help="a robot log (.parquet/.csv) instead of a rollout")
    p.add_argument("--steps", type=int, default=1000, help="policy steps to roll out")
    p.add_argument("--envs", type=int, default=1, help="robots per run")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--save", default=None, metavar="FILE.rrd", help="recording to write (default: a temp file)")
    p.add_argument("--video", default=None, metavar="FILE.gif", help="also render the (first) robot's rollout "
                   "as a GIF, the camera tracking it (headless: MuJoCo's offscreen renderer on EGL)")
    p.add_argument("--serve-web", action="store_true", help="serve the recording in Rerun's web viewer")
    p.add_argument("--bind", default="127.0.0.1", help="address the web viewer binds (default: this machine only)")
    p.add_argument("--port", type=int, default=9090, help="web viewer port")
    p.add_argument("--check", default=None, metavar="FILE.rrd", help="read a recording back (no viewer): each robot's "
                   "contact pattern (trot / pace / bound / pronk / mixed) and speed per command")
    p.add_argument("--json", action="store_true", help="with --check: one JSON line per robot")


def replay_command(args: argparse.Namespace) -> int:
    from lab.replay.recording import replay, serve_web

    if args.check:
        from lab.replay.check import check_recording, describe

        if args.run or args.log or args.save or args.serve_web:
            raise UserInputError("--check reads a recording: give it alone (no --run, --log, --save or --serve-web)")
        for row in check_recording(args.check):
            print(json.dumps(row) if args.json else describe(row))
        return 0
    if args.serve_web and args.save:
        raise UserInputError("--save and --serve-web exclude each other: save a file, or serve it")
    student = None
    if args.pretrained:
        from lab.results.pretrained import pretrained

        if args.run or args.log:
            raise UserInputError("--pretrained names the policy: leave out --run and --log")
        args.run = [pretrained(args.pretrained)]
        student = pretrained(args.pretrained, student=True) if args.student else None
    elif args.student:
        raise UserInputError("--student goes with --pretrained NAME")
    path = replay(args.run, args.log, args.steps, args.seed, args.save, args.envs, args.video, student)
    if args.video:
        print(f"wrote {args.video}")
    if args.serve_web:
        return serve_web(path, args.bind, args.port, temporary=args.save is None)
    print(f"wrote {path}; view it with `.venv/bin/rerun {path}`")
    return 0
