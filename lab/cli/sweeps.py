"""The commands `lab sweep [run|status]`. Each: its arguments, then its handler."""

from __future__ import annotations

import argparse
import json
import sys


def sweep_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", nargs="?", choices=("run", "status"), default="run",
                   help="run (default; resumes a started study) or status")
    p.add_argument("--study", required=True, help="a study name in studies/ or a .toml path")
    p.add_argument("--storage", default=None,
                   help="journal file PATH.log (default <data>/optuna/journal.log, one machine) or postgresql://...")
    p.add_argument("--workers", type=int, default=1, help="local worker processes")
    p.add_argument("--trials", type=int, default=None, help="trials of a search study (default: the file's)")
    p.add_argument("--profile", default=None, help="training profile (default: the file's)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="config override for every training")
    p.add_argument("--json", action="store_true")


def sweep_command(args: argparse.Namespace) -> int:
    from lab.sweep.driver import format_status, status, sweep

    if args.action == "status":
        s = status(args.study, args.storage)
    else:
        s = sweep(args.study, args.storage, args.workers, args.trials, args.profile, args.set or [])
    print(json.dumps(s, default=str) if args.json else format_status(s))
    # like `lab train` on divergence: exit 3 once the study has ended, one line per trial that failed by its own
    # error (a trial whose worker died has no failure and was re-queued)
    failed = [r for r in s["trials"] if r["state"] == "FAIL" and r["failure"]]
    if args.action != "status" and failed:
        for r in failed:
            print(f"error: trial {r['trial']} FAILED: {r['failure']}", file=sys.stderr)
        return 3
    return 0
