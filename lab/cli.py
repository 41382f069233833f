"""The `lab` command line: one table of commands, each a thin layer over a public function.

Bad input (config, files, robot models) ends with one line on stderr, `error: ...`, and exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass

from trainers.errors import UserInputError


def _quiet_third_party() -> None:
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")


# ----------------------------------------------------------------------------------------- handlers
def _env_check(args: argparse.Namespace) -> int:
    from lab.envcheck import env_check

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


def _bench_env(args: argparse.Namespace) -> int:
    import math

    from lab.bench import bench_env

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


def _actuator_generate(args: argparse.Namespace) -> int:
    from lab.actuator import generate

    rows = generate(args.out, args.seconds, args.envs, args.seed, args.robot_xml)
    print(f"wrote {rows} rows to {args.out}")
    return 0


def _actuator_fit(args: argparse.Namespace) -> int:
    from lab.actuator import fit

    report = fit(args.log, args.out, args.epochs, args.seed, args.holdout)
    print(report.table())
    print(f"held-out samples {report.test_samples}, training samples {report.train_samples}; wrote {args.out}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    from lab.evaluate import evaluate_onnx, evaluate_run
    from reports.robot_log import write

    if not args.out.endswith((".parquet", ".csv")):
        raise UserInputError(f"--out {args.out!r}: use a .parquet or .csv file name")
    _use_pretrained(args)
    if bool(args.run) == bool(args.policy):
        raise UserInputError("give --run RUN_ID (a teacher) or --policy DIR/policy.onnx (an exported student)")
    if args.run and not args.allow_unfinished:
        from lab import tracking

        status = tracking.get_run(args.run).info.status
        if status != "FINISHED":
            raise UserInputError(f"run {args.run} is {status}, not FINISHED; pass --allow-unfinished to evaluate "
                                 f"its latest checkpoint anyway")
    if args.steps < 1:
        raise UserInputError(f"--steps must be >= 1 (policy steps at 50 Hz), got {args.steps}")
    folder = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(folder):
        raise UserInputError(f"--out {args.out!r}: folder {folder} does not exist")
    conditions = dict(overrides=tuple(args.set or ()), robot_xml=args.robot_xml)
    log = (evaluate_run(args.run, args.steps, args.seed, **conditions) if args.run
           else evaluate_onnx(args.policy, args.steps, args.seed, **conditions))
    write(log, args.out)
    print(f"wrote {len(log.frame)} steps of {log.meta.configuration} ({log.meta.run_id}) to {args.out}")
    from reports.command_tracking import command_tracking, describe, tracks_commands

    rows = command_tracking(log)
    falls = int(log.frame.attrs.get("falls", 0))
    print(f"speed tracking (after {1.0:.0f} s of each command): {describe(rows)}")
    verdict = "walks" if tracks_commands(rows) and falls == 0 else "does not walk"
    print(f"{log.meta.configuration}: {verdict} on this log (speed within 0.1 m/s, |vy| <= 0.1; {falls} falls; "
          f"the whole verdict, trot and falls over 256 robots: `lab walk-check`)")
    return 0


def _distill(args: argparse.Namespace) -> int:
    from lab.distill import distill
    from trainers.student.dagger import DaggerConfig

    from lab.config.overrides import apply_override

    cfg = DaggerConfig()
    names = [f.name for f in dataclasses.fields(DaggerConfig)]
    for assignment in args.set or ():
        if assignment.split("=", 1)[0].strip() not in names:
            raise UserInputError(f"--set {assignment}: lab distill's settings are {', '.join(names)}")
        apply_override(cfg, assignment)
    if args.iterations is not None:
        cfg.iterations = args.iterations
    if args.envs is not None:
        cfg.num_envs = args.envs
    distill(args.teacher, cfg, args.seed, threads=args.threads)
    return 0


def _export(args: argparse.Namespace) -> int:
    from lab.export import export

    meta = export(args.run, args.out)
    print(f"wrote {os.path.join(args.out, 'policy.onnx')} and policy.json (history {meta['history_length']} x "
          f"{meta['inputs']['obs_history'][2]} -> 12 actions)")
    return 0


def _import_log(args: argparse.Namespace) -> int:
    from reports.import_unitree import import_unitree, resolve_mapping
    from reports.robot_log import write

    if not args.out.endswith((".parquet", ".csv")):
        raise UserInputError(f"--out {args.out!r}: use a .parquet or .csv file name")
    log = import_unitree(args.file, args.config, resolve_mapping(args.mapping, args.map or []), args.run_id)
    write(log, args.out)
    print(f"wrote {len(log.frame)} steps at {log.meta.rate_hz:.1f} Hz ({args.config}, real) to {args.out}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from lab import report

    picked = sum(x is not None and x is not False for x in (args.table, args.figure, args.all or None))
    if picked != 1:
        raise UserInputError("choose one of --table rewards|rewards_iqm|real_robot|real_robot_iqm, --figure "
                             "curves|real_robot, --all")
    if args.last_k < 1:
        raise UserInputError(f"--last-k must be >= 1 (iterations averaged per run), got {args.last_k}")
    sel = dict(run_ids=args.runs, experiment=args.experiment, study=args.study, where=tuple(args.where or ()))
    if args.source:
        from lab.results import ResultSet

        if args.experiment or args.logs:
            raise UserInputError("--from reads the runs and robot logs of a results folder: leave out --experiment "
                                 "and --logs (--runs and --study select among its runs)")
        sel["source"] = ResultSet(args.source)
    if args.all:
        if not args.out:
            raise UserInputError("--all needs --out DIR")
        if args.video_steps < 1:
            raise UserInputError(f"--video-steps must be >= 1, got {args.video_steps}")
        result = report.report_all(args.out, logs=args.logs, last_k=args.last_k, videos=not args.no_video,
                                   video_steps=args.video_steps, **sel)
        print(f"wrote {len(result['written'])} files to {args.out}; open {os.path.join(args.out, 'index.md')}")
        return 0
    if args.figure:
        paths = report.figure(args.figure, args.out or ".", logs=args.logs, window=args.window, **sel)
        print("wrote " + ", ".join(paths))
        return 0
    text = report.table_text(args.table, args.format, logs=args.logs, last_k=args.last_k, pvalues=args.pvalues,
                             torque_safe_frac=args.torque_safe_frac, torque_rate_safe=args.torque_rate_safe, **sel)
    if args.out:
        from reports.tables import RENDERERS

        path = report._write(os.path.join(args.out, f"{args.table}.{RENDERERS[args.format][1]}"), text)
        print(f"wrote {path}")
    else:
        print(text, end="")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from lab.replay import replay, serve_web

    if args.check:
        from lab.replay_check import check_recording, describe

        if args.run or args.log or args.save or args.serve_web:
            raise UserInputError("--check reads a recording: give it alone (no --run, --log, --save or --serve-web)")
        for row in check_recording(args.check):
            print(json.dumps(row) if args.json else describe(row))
        return 0
    if args.serve_web and args.save:
        raise UserInputError("--save and --serve-web exclude each other: save a file, or serve it")
    student = None
    if args.pretrained:
        from lab.pretrained import pretrained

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


def _sweep(args: argparse.Namespace) -> int:
    from lab.sweep import format_status, status, sweep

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


def _demo(args: argparse.Namespace) -> int:
    from lab.demo import demo

    demo(args.profile, args.seed, args.eval_steps)
    return 0


def _bench_learn(args: argparse.Namespace) -> int:
    from lab.bench_learn import bench_learn, measure

    if args.every < 1 or args.protocol_robots < 0:
        raise UserInputError("--every must be >= 1 and --protocol-robots >= 0")
    seeds = _int_list(args.eval_seeds, "--eval-seeds")
    results = ([measure(r, args.threshold, args.every, seeds, args.protocol_robots) for r in args.runs] if args.runs
               else bench_learn(args.profile, args.configs, args.seed, args.threshold, args.every, seeds,
                                args.protocol_robots))
    for r in results:
        print(json.dumps(r))
    return 0


def _int_list(text: str, flag: str) -> tuple[int, ...]:
    """'0' or '0,1,2' -> (0,) or (0, 1, 2); anything else is a one-line error."""
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise UserInputError(f"{flag} takes integers separated by commas (e.g. 0,1,2), got {text!r}") from None
    if len(set(values)) != len(values):
        raise UserInputError(f"{flag} lists a seed twice: {text!r}")
    return values


def _use_pretrained(args: argparse.Namespace) -> None:
    """``--pretrained NAME [--student]`` (lab/pretrained.py) as the --run (or --policy) it stands for."""
    if not args.pretrained:
        if args.student:
            raise UserInputError("--student goes with --pretrained NAME")
        return
    from lab.pretrained import pretrained

    if args.run or args.policy:
        raise UserInputError("--pretrained names the policy: leave out --run and --policy")
    if args.student:
        args.policy = pretrained(args.pretrained, student=True)
    else:
        args.run = pretrained(args.pretrained)


def _add_pretrained(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pretrained", default=None, metavar="NAME", help="a policy shipped with the package "
                   "(baseline, no_aux, with_aux: seed 0 of the cpu profile), imported into the store on first use")
    p.add_argument("--student", action="store_true", help="with --pretrained: its distilled, exported student")


def _walk_check(args: argparse.Namespace) -> int:
    from lab.walk_check import describe, first_walking_at_every_seed, walk_check_seeds

    if args.every < 1 or args.eval_steps < 100 or args.gait_envs < 1 or args.protocol_robots < 0:
        raise UserInputError("--every and --gait-envs must be >= 1, --protocol-robots >= 0 and --eval-steps >= 100 "
                             "(2 s at 50 Hz)")
    seeds = _int_list(args.seed, "--seed")
    human = sys.stderr if args.json else sys.stdout  # with --json, stdout carries the JSON alone
    _use_pretrained(args)
    if bool(args.run) == bool(args.policy):
        raise UserInputError("give --run RUN_ID (a teacher's checkpoints) or --policy DIR/policy.onnx (an exported student)")
    if args.policy:
        from lab.walk_check import walk_check_onnx

        rows = walk_check_onnx(args.policy, seeds, lambda row: print(describe(row), file=human, flush=True),
                               eval_steps=args.eval_steps, gait_envs=args.gait_envs)
        walked = [str(r["seed"]) for r in rows if r["walks"]]
        print(f"{args.policy}: walks at {len(walked)} of {len(rows)} eval seeds ({','.join(walked) or 'none'} of "
              f"{','.join(map(str, seeds))}): {'walks' if len(walked) == len(rows) else 'does not walk'}", file=human)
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


def _train(args: argparse.Namespace) -> int:
    from lab.config.presets import resolve
    from lab.train import train
    from trainers.ppo.idh_ppo import TrainingDivergedError

    if args.resume and (args.set or args.robot_xml or args.device):
        raise UserInputError("--resume continues a run with its recorded config; drop --set/--robot-xml/--device")
    overrides = list(args.set or [])
    if args.device:  # the whole run: policy and PPO, and the physics when env.backend=warp
        overrides += [f"run.device={args.device}", f"env.warp.device={args.device}"]
    cfg = None if args.resume else resolve(args.config, args.profile, args.seed, overrides, args.robot_xml)
    try:
        run_id = train(cfg, resume=args.resume)
    except TrainingDivergedError as exc:
        print(f"error: {exc}; the MLflow run is marked FAILED", file=sys.stderr)
        return 3
    print(f"finished run {run_id}")
    return 0


def _runs(args: argparse.Namespace) -> int:
    from lab.runs import format_runs, list_runs

    rows = list_runs(args.experiment)
    print(json.dumps(rows) if args.json else format_runs(rows))
    return 0


def _config_show(args: argparse.Namespace) -> int:
    from lab.config.io import to_json
    from lab.config.presets import resolve

    print(to_json(resolve(args.config, args.profile, args.seed, args.set or [], args.robot_xml)))
    return 0


# ------------------------------------------------------------------------------------ command table
@dataclass(frozen=True)
class Command:
    path: tuple[str, ...]
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def _args_env_check(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot-xml", default=None, help="GO2 MJCF (default: the model shipped in the package)")
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--terrain", choices=("flat", "rough"), default="flat")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _args_bench_env(p: argparse.ArgumentParser) -> None:
    p.add_argument("--envs", type=int, default=1024)
    p.add_argument("--terrain", choices=("flat", "rough"), default="flat")
    p.add_argument("--seconds", type=float, default=20.0, help="measuring time (after warm-up)")
    p.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0: one per core)")
    p.add_argument("--shards", type=int, default=None, help="Batch shards, one Python thread each (default: env.shards)")
    p.add_argument("--actuator", choices=("net", "pd", "plant"), default="net")
    p.add_argument("--backend", choices=("batch", "warp"), default="batch", help="physics engine (env.backend)")
    p.add_argument("--device", default="cpu", help="warp's device with --backend warp: cpu or cuda[:N] (env.warp.device)")
    p.add_argument("--json", action="store_true", help="print only the JSON line")


def _args_distill(p: argparse.ArgumentParser) -> None:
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


def _args_export(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, metavar="RUN_ID", help="a student run made by `lab distill`")
    p.add_argument("--out", required=True, help="folder for policy.onnx and policy.json")


def _args_eval(p: argparse.ArgumentParser) -> None:
    _add_pretrained(p)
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


def _args_import_log(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="a real GO2 log (CSV or Parquet) from the Unitree SDK's low-level state")
    p.add_argument("--config", required=True, help="configuration the policy was trained with")
    p.add_argument("--mapping", default="unitree", help="column mapping (see reports/import_unitree.py)")
    p.add_argument("--map", action="append", metavar="KEY=COLUMN", help="override one mapping entry")
    p.add_argument("--run-id", default="", help="training run of the deployed policy, if known")
    p.add_argument("--out", required=True, help="robot log to write (.parquet or .csv)")


def _args_report(p: argparse.ArgumentParser) -> None:
    from lab.video import GAIT_STEPS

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
    p.add_argument("--from", dest="source", default=None, metavar="results/NAME",
                   help="read runs and robot logs from a results folder (`lab results export`), not the MLflow store")
    p.add_argument("--last-k", type=int, default=100, help="iterations averaged per run for the reward table")
    p.add_argument("--pvalues", action="store_true", help="Welch p-values against the baseline")
    p.add_argument("--format", choices=("latex", "md", "csv"), default="md")
    p.add_argument("--out", default=None, help="folder to write into (default: print tables, figures to .)")
    p.add_argument("--window", type=int, default=250, help="policy steps in the real-robot figure")
    p.add_argument("--no-video", action="store_true", help="with --all: no gait GIFs")
    p.add_argument("--video-steps", type=int, default=GAIT_STEPS,
                   help="with --all: policy steps of each gait GIF rendered from the store (a results folder's are copied)")
    p.add_argument("--torque-safe-frac", type=float, default=0.8, help="safe |tau| as a share of the limit")
    p.add_argument("--torque-rate-safe", type=float, default=300.0, help="safe |dtau/dt| [N m/s]")


def _args_replay(p: argparse.ArgumentParser) -> None:
    _add_pretrained(p)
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


def _args_sweep(p: argparse.ArgumentParser) -> None:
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


def _args_demo(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", default="demo")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-steps", type=int, default=1000)


def _args_bench_learn(p: argparse.ArgumentParser) -> None:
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


def _args_walk_check(p: argparse.ArgumentParser) -> None:
    from lab.config.schema import INFO_PROTOCOL_ROBOTS

    _add_pretrained(p)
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


def _args_generate(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="log file to write (.parquet or .csv)")
    p.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per robot")
    p.add_argument("--envs", type=int, default=16, help="robots simulated at once")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--robot-xml", default=None)


def _args_fit(p: argparse.ArgumentParser) -> None:
    p.add_argument("--log", required=True, help="actuator log (.parquet or .csv; see trainers/actuator/logs.py)")
    p.add_argument("--out", required=True, help="net file to write")
    p.add_argument("--epochs", type=int, default=6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--holdout", type=float, default=0.2, help="share of each segment held out for RMSE/R^2")


def _args_config(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default="with_aux", help="baseline | no_aux | with_aux")
    p.add_argument("--profile", default="cpu", help="paper | cpu | cpu_plain | cpu_pd | demo | smoke (docs/training.md, profiles)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override, e.g. ppo.learning_rate=5e-4")
    p.add_argument("--robot-xml", default=None, help="GO2 MJCF (config robot.xml)")


def _args_train(p: argparse.ArgumentParser) -> None:
    _args_config(p)
    p.add_argument("--resume", metavar="RUN_ID", default=None, help="continue a killed run from its last checkpoint")
    p.add_argument("--device", default=None, help="cpu or cuda[:N] for the whole run: policy and PPO (run.device), "
                   "and the physics with --set env.backend=warp (env.warp.device); default cpu")


def _results_export(args: argparse.Namespace) -> int:
    from lab.results import export_results, runs_to_export

    runs = runs_to_export(args.run, args.study, args.experiment)
    manifest = export_results(runs, args.out, args.logs, video=not args.no_video)
    print(f"exported {len(runs)} run(s) to {args.out}: {len(manifest['runs'])} in the folder, "
          f"{len(manifest['files'])} files, {manifest['bytes'] / 1e6:.2f} MB (manifest.json)")
    return 0


def _results_import(args: argparse.Namespace) -> int:
    from lab.results import import_results

    for source, rid, what in import_results(args.folder):
        print(f"{source}: {what} as {rid}" if what == "imported" else f"{source}: already in the store as {rid}")
    return 0


def _args_results_export(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", nargs="+", metavar="RUN_ID", help="these runs (teachers or students)")
    p.add_argument("--study", default=None, help="a sweep study's teachers (tag idh.study) and their students")
    p.add_argument("--experiment", default=None, help="every teacher and student of an MLflow experiment")
    p.add_argument("--out", required=True, metavar="results/NAME", help="results folder (created, or added to)")
    p.add_argument("--logs", nargs="+", metavar="DIR", help="where to find the runs' robot logs (default: <data>/logs)")
    p.add_argument("--no-video", action="store_true",
                   help="leave out each policy's gait.gif (10 s of the protocol, ~20 s to render a run)")


def _args_results_import(p: argparse.ArgumentParser) -> None:
    p.add_argument("folder", metavar="results/NAME", help="a results folder written by `lab results export`")


def _args_runs(p: argparse.ArgumentParser) -> None:
    p.add_argument("--experiment", default=None, help="only this MLflow experiment")
    p.add_argument("--json", action="store_true")


COMMANDS: tuple[Command, ...] = (
    Command(("train",), "train a teacher (PPO + ID head) as one MLflow run", _args_train, _train),
    Command(("sweep",), "run or resume an Optuna study (`lab sweep status` for its table)", _args_sweep, _sweep),
    Command(("replay",), "record rollouts (or a robot log) as a Rerun recording: robots in 3D and their signals",
            _args_replay, _replay),
    Command(("demo",), "train the three configurations briefly, evaluate them, write the report bundle",
            _args_demo, _demo),
    Command(("runs",), "list trainings: config, seed, profile, status, iterations, tracking reward",
            _args_runs, _runs),
    Command(("distill",), "train a student (TCN history encoder) from a teacher by online DAgger",
            _args_distill, _distill),
    Command(("export",), "export a student (no ID head) as ONNX with its metadata", _args_export, _export),
    Command(("eval",), "roll a trained policy out under the paper's command protocol; write a robot log",
            _args_eval, _eval),
    Command(("import-log",), "convert a real GO2 log (Unitree SDK low-level state) into the robot-log schema",
            _args_import_log, _import_log),
    Command(("report",), "the paper's tables and figures from runs and robot logs (--table, --figure, --all)",
            _args_report, _report),
    Command(("results", "export"), "write runs (config, metrics, policy, walk-check, robot logs) as files + manifest",
            _args_results_export, _results_export),
    Command(("results", "import"), "restore a results folder's runs into the MLflow store (checked; idempotent)",
            _args_results_import, _results_import),
    Command(("config", "show"), "print the resolved config (every --set key is a path in it)",
            _args_config, _config_show),
    Command(("env", "check"), "build the env, hold the default stance, print dims, mass, base height",
            _args_env_check, _env_check),
    Command(("bench", "env"), "full env step vs raw MuJoCo physics throughput (last line: JSON)",
            _args_bench_env, _bench_env),
    Command(("bench", "learn"), "train each configuration once; minutes and env steps to walking (walk-check)",
            _args_bench_learn, _bench_learn),
    Command(("walk-check",), "does a teacher walk? speed on the protocol, trot and falls at every checkpoint",
            _args_walk_check, _walk_check),
    Command(("actuator", "generate"), "write actuator logs from the reference actuator plant",
            _args_generate, _actuator_generate),
    Command(("actuator", "fit"), "fit the actuator network to a log; report per-joint RMSE and R^2",
            _args_fit, _actuator_fit),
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
    _quiet_third_party()
    args = build_parser().parse_args(argv)
    try:
        return args._run(args)
    except UserInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
