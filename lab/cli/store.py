"""The commands `lab runs` and `lab results export|import`. Each: its arguments, then its handler."""

from __future__ import annotations

import argparse
import json


def runs_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--experiment", default=None, help="only this MLflow experiment")
    p.add_argument("--json", action="store_true")


def runs_command(args: argparse.Namespace) -> int:
    from lab.store.runs import format_runs, list_runs

    rows = list_runs(args.experiment)
    print(json.dumps(rows) if args.json else format_runs(rows))
    return 0


def results_export_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", nargs="+", metavar="RUN_ID", help="these runs (teachers or students)")
    p.add_argument("--study", default=None, help="a sweep study's teachers (tag idh.study) and their students")
    p.add_argument("--experiment", default=None, help="every teacher and student of an MLflow experiment")
    p.add_argument("--out", required=True, metavar="results/NAME", help="results folder (created, or added to)")
    p.add_argument("--logs", nargs="+", metavar="DIR", help="where to find the runs' robot logs (default: <data>/logs)")
    p.add_argument("--no-video", action="store_true",
                   help="leave out each policy's gait.gif (10 s of the protocol, ~20 s to render a run)")


def results_export_command(args: argparse.Namespace) -> int:
    from lab.results.export import export_results, runs_to_export

    runs = runs_to_export(args.run, args.study, args.experiment)
    manifest = export_results(runs, args.out, args.logs, video=not args.no_video)
    print(f"exported {len(runs)} run(s) to {args.out}: {len(manifest['runs'])} in the folder, "
          f"{len(manifest['files'])} files, {manifest['bytes'] / 1e6:.2f} MB (manifest.json)")
    return 0


def results_import_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("folder", metavar="results/NAME", help="a results folder written by `lab results export`")


def results_import_command(args: argparse.Namespace) -> int:
    from lab.results.importer import import_results

    for source, rid, what in import_results(args.folder):
        print(f"{source}: {what} as {rid}" if what == "imported" else f"{source}: already in the store as {rid}")
    return 0
