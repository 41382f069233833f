"""The commands `lab report` and `lab import-log`. Each: its arguments, then its handler."""

from __future__ import annotations

import argparse
import os
import sys

from lab.cli.common import check_writable
from reports.paper_values import CONVERGED_WINDOW
from trainers.errors import UserInputError


def report_arguments(p: argparse.ArgumentParser) -> None:
    from lab.replay.video import GAIT_STEPS

    p.add_argument("--table", choices=("rewards", "rewards_iqm", "real_robot", "real_robot_iqm"), default=None,
                   help="a paper table (mean, 95%% t interval) or its _iqm form (IQM, bootstrap interval, "
                        "probability of improvement over the baseline)")
    p.add_argument("--figure", choices=("curves", "real_robot"), default=None)
    p.add_argument("--all", action="store_true", help="every table and figure, index.md, manifest.json")
    p.add_argument("--runs", nargs="+", metavar="RUN_ID", help="training runs (default: every finished one)")
    p.add_argument("--experiment", default=None, help="only runs of this MLflow experiment (e.g. idh-cpu)")
    p.add_argument("--study", default=None, help="only runs of this sweep study")
    p.add_argument("--where", action="append", metavar="KEY=VALUE",
                   help="only runs whose recorded config has this value (repeatable), e.g. run.iterations=400")
    p.add_argument("--logs", nargs="+", metavar="DIR|FILE", help="robot logs (default: <data>/logs)")
    p.add_argument("--policy", choices=("teacher", "student"), default=None,
                   help="only the robot logs this policy drove (default: every log; --all with both kinds: the "
                        "students' metric tables, the teachers' beside them)")
    p.add_argument("--from", dest="source", default=None, metavar="results/NAME",
                   help="read runs and robot logs from a results folder (`lab results export`), not the MLflow store")
    p.add_argument("--last-k", type=int, default=CONVERGED_WINDOW,
                   help=f"iterations averaged per run for the reward table, up to its selected checkpoint (default "
                        f"{CONVERGED_WINDOW}: Table III's window, reports/paper_values.py)")
    p.add_argument("--pvalues", action="store_true", help="Welch p-values against the baseline")
    p.add_argument("--format", choices=("latex", "md", "csv"), default="md")
    p.add_argument("--out", default=None, help="folder to write into (default: print tables, figures to .)")
    p.add_argument("--window", type=int, default=250, help="policy steps in the real-robot figure")
    p.add_argument("--no-video", action="store_true", help="with --all: no gait GIFs")
    p.add_argument("--update-md", metavar="PAGE.md", default=None,
                   help="with --all: fill the page's generated blocks (<!-- lab report: NAME -->) with the tables")
    p.add_argument("--check-md", metavar="PAGE.md", default=None,
                   help="with --all: exit 1 naming the page's blocks that differ from the tables (nothing written)")
    p.add_argument("--video-steps", type=int, default=GAIT_STEPS,
                   help="with --all: policy steps of each gait GIF rendered from the store (a results folder's are copied)")
    p.add_argument("--torque-safe-frac", type=float, default=0.8, help="safe |tau| as a share of the limit")
    p.add_argument("--torque-rate-safe", type=float, default=300.0, help="safe |dtau/dt| [N m/s]")


def _map_study(name: str | None):
    """The study file ``name`` names when it is a coefficient map (kind "map"), else None (``--study`` then selects
    runs by their study tag, as for the paper's tables)."""
    from lab.sweep.spec import STUDIES_DIR, load_spec

    if not name or not (name.endswith(".toml") and os.path.isfile(name) or (STUDIES_DIR / f"{name}.toml").is_file()):
        return None
    spec = load_spec(name)
    return spec if spec.kind == "map" else None


def map_folders(spec, source: str | None) -> list[str]:
    """The map's folder (``--from``, else the study's ``results`` once it holds a manifest) and those it reuses."""
    own = source or (spec.results if os.path.isfile(os.path.join(spec.results or "", "manifest.json")) else None)
    return list(dict.fromkeys(f for f in [own, *spec.reuses] if f))


def map_report_command(spec, args: argparse.Namespace) -> int:
    """`lab report --study MAP --out DIR [--from results/NAME] [--update-md|--check-md PAGE]`: the map's bundle."""
    from lab.reporting.map_report import MapDesign, map_report
    from lab.results.read import ResultSet
    from lab.sweep.map_design import map_trials

    if args.table or args.figure or args.runs or args.experiment or args.logs or args.where:
        raise UserInputError(f"study {spec.name} is a coefficient map: `lab report --study {spec.name} --out DIR` "
                             f"writes all of its tables and figures (--from, --update-md, --check-md go with it)")
    if not args.out:
        raise UserInputError(f"lab report --study {spec.name} needs --out DIR")
    page = args.update_md or args.check_md
    if args.update_md and args.check_md:
        raise UserInputError("give --update-md or --check-md, not both")
    if page and not os.path.isfile(page):
        raise UserInputError(f"{page!r} does not exist; write the page with its block markers first")
    design = MapDesign(spec.name, spec.profile, tuple((p.alpha_dyn, p.w_dyn, p.head, s) for p, s in map_trials(spec)),
                       os.path.basename(args.source or spec.results or ""))
    result = map_report(design, [ResultSet(f) for f in map_folders(spec, args.source)], args.out)
    print(f"wrote {len(result['written'])} files to {args.out}; open {os.path.join(args.out, 'index.md')}")
    return _page_blocks(page, bool(args.update_md), result["written"], args.source or spec.results) if page else 0


def report_command(args: argparse.Namespace) -> int:
    from lab.reporting import report

    spec = _map_study(args.study)
    if spec is not None:
        return map_report_command(spec, args)

    picked = sum(x is not None and x is not False for x in (args.table, args.figure, args.all or None))
    if picked != 1:
        raise UserInputError("choose one of --table rewards|rewards_iqm|real_robot|real_robot_iqm, --figure "
                             "curves|real_robot, --all")
    if (args.update_md or args.check_md) and not args.all:
        raise UserInputError("--update-md and --check-md fill or check a page from the bundle: add --all --out DIR")
    if args.last_k < 1:
        raise UserInputError(f"--last-k must be >= 1 (iterations averaged per run), got {args.last_k}")
    sel = dict(run_ids=args.runs, experiment=args.experiment, study=args.study, where=tuple(args.where or ()))
    if args.source:
        from lab.results.read import ResultSet

        if args.experiment or args.logs:
            raise UserInputError("--from reads the runs and robot logs of a results folder: leave out --experiment "
                                 "and --logs (--runs and --study select among its runs)")
        sel["source"] = ResultSet(args.source)
    if args.all:
        if not args.out:
            raise UserInputError("--all needs --out DIR")
        if args.video_steps < 1:
            raise UserInputError(f"--video-steps must be >= 1, got {args.video_steps}")
        page = args.update_md or args.check_md
        if args.update_md and args.check_md:
            raise UserInputError("give --update-md or --check-md, not both")
        if page and not os.path.isfile(page):
            raise UserInputError(f"{page!r} does not exist; write the page with its block markers first "
                                 "(reports/generated_blocks.py)")
        result = report.report_all(args.out, logs=args.logs, last_k=args.last_k, videos=not args.no_video,
                                   video_steps=args.video_steps, policy=args.policy, **sel)
        print(f"wrote {len(result['written'])} files to {args.out}; open {os.path.join(args.out, 'index.md')}")
        return _page_blocks(page, bool(args.update_md), result["written"], args.source) if page else 0
    if args.figure:
        paths = report.figure(args.figure, args.out or ".", logs=args.logs, window=args.window, policy=args.policy,
                              **sel)
        print("wrote " + ", ".join(paths))
        return 0
    text = report.table_text(args.table, args.format, logs=args.logs, last_k=args.last_k, pvalues=args.pvalues,
                             torque_safe_frac=args.torque_safe_frac, torque_rate_safe=args.torque_rate_safe,
                             policy=args.policy, **sel)
    if args.out:
        from reports.tables import RENDERERS

        path = report.write_text(os.path.join(args.out, f"{args.table}.{RENDERERS[args.format][1]}"), text)
        print(f"wrote {path}")
    else:
        print(text, end="")
    return 0


def _page_blocks(page: str, update: bool, written: list[str], source: str | None) -> int:
    """Fill (``update``) or check the generated blocks of ``page`` against the bundle's Markdown tables."""
    from lab.reporting.report import write_text
    from reports.generated_blocks import fill, stale

    tables = {os.path.splitext(os.path.basename(p))[0]: open(p).read() for p in written
              if p.endswith(".md") and os.path.basename(p) != "index.md"}
    text = open(page).read()
    if update:
        write_text(page, fill(text, tables, page))
        print(f"updated the generated blocks of {page}")
        return 0
    differ = stale(text, tables, page)
    if differ:
        print(f"error: {page}: block(s) {', '.join(differ)} differ from the report"
              f"{' of ' + source if source else ''}; regenerate them with `lab report --all ... --update-md {page}`",
              file=sys.stderr)
        return 1
    print(f"{page}: every generated block equals the report")
    return 0


def import_log_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="a real GO2 log (CSV or Parquet) from the Unitree SDK's low-level state")
    p.add_argument("--config", required=True, help="configuration the policy was trained with")
    p.add_argument("--mapping", default="unitree", help="column mapping (see reports/import_unitree.py)")
    p.add_argument("--map", action="append", metavar="KEY=COLUMN", help="override one mapping entry")
    p.add_argument("--run-id", default="", help="training run of the deployed policy, if known")
    p.add_argument("--policy", choices=("student", "teacher"), default="student",
                   help="the policy on the robot (default student: the deployed one, observations only)")
    p.add_argument("--out", required=True, help="robot log to write (.parquet or .csv)")


def import_log_command(args: argparse.Namespace) -> int:
    from reports.import_unitree import import_unitree, resolve_mapping
    from reports.robot_log import write

    if not args.out.endswith((".parquet", ".csv")):
        raise UserInputError(f"--out {args.out!r}: use a .parquet or .csv file name")
    check_writable(args.out, "--out")
    log = import_unitree(args.file, args.config, resolve_mapping(args.mapping, args.map or []), args.run_id,
                         args.policy)
    write(log, args.out)
    print(f"wrote {len(log.frame)} steps at {log.meta.rate_hz:.1f} Hz ({args.config}, real) to {args.out}")
    return 0
