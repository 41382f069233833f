"""Running a study: the parent (pre-flight, queue, workers, recovery of dead workers) and its status table."""

from __future__ import annotations

import multiprocessing as mp
import os
import time

from lab.store import tracking
from lab.sweep import storage as sweep_storage
from lab.sweep.objective import baseline_tracking, check_points
from lab.sweep.spec import StudySpec, load_spec
from lab.sweep.study import STAGE_KEY, create_study, enqueue_missing, open_storage, stage_key
from lab.sweep.map_status import format_map_status, map_status
from lab.sweep.map_trial import check_reuses, run_map_trial
from lab.sweep.trial import run_trial
from trainers.errors import UserInputError

def _import_the_pipeline() -> None:
    """Import now every module a trial imports on the way (training, the student stage, exports): a worker runs
    for hours, and a module first imported at its student stage would otherwise be read from the checkout as it
    is then, not as it was when the worker started (an edited checkout failed a study this way)."""
    import importlib

    for name in ("lab.training.train", "lab.training.distill", "lab.training.export", "lab.evaluation.evaluate",
                 "lab.evaluation.walk_check", "lab.results.export", "lab.replay.video", "reports.robot_log"):
        importlib.import_module(name)


def _worker(spec_path: str, profile: str | None, url: str, env: dict, overrides: list[str], worker: int,
            parent_pid: int) -> None:
    """A worker process: take queued trials until none is left; dies with its parent."""
    sweep_storage.die_with_parent(parent_pid)
    os.environ.update(env)
    lease = sweep_storage.WorkerLease()
    spec = load_spec(spec_path, profile)
    spec.overrides = list(overrides)
    if not spec.stand_in:  # a stand-in worker never imports torch
        import torch

        torch.set_num_threads(1)
        _import_the_pipeline()
    study = create_study(spec, open_storage(url, spec), worker + 1 + os.getpid() % 997 * 10)
    base_track = baseline_tracking(spec) if spec.kind == "search" else 0.0
    from optuna.trial import TrialState

    taken_over: list[int] = []
    while study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
        # any error (a TrainingDivergedError or another) fails only its trial (run_trial prints why; `lab sweep
        # status` shows it) and the worker goes on
        try:
            study.optimize(lambda t: run_map_trial(t, spec, taken_over, lease) if spec.kind == "map"
                           else run_trial(t, spec, base_track, taken_over, lease), n_trials=1, catch=(Exception,))
        except ValueError:  # Optuna cannot tell a trial another process already failed
            if not taken_over:
                raise
            print(f"worker {worker}: trial {taken_over.pop()} was taken over by its retry", flush=True)


def recover(study, spec: StudySpec, journal: bool, progress: bool = True) -> list[int]:
    """Fail and re-queue the trials whose workers died; end their MLflow runs KILLED; return the trials."""
    reaped = sweep_storage.reap_orphans(study, journal, int(spec.fault.get("max_retry", 3)))
    closed = sweep_storage.close_orphan_runs(study, spec.name, spec.experiment)
    if progress and (reaped or closed):
        print(f"study {spec.name}: trial(s) {reaped} lost their worker and were re-queued; {closed} MLflow run(s) "
              "ended KILLED", flush=True)
    return reaped


def sweep(name: str, storage: str | None = None, workers: int = 1, trials: int | None = None,
          profile: str | None = None, overrides: list[str] | None = None, progress: bool = True) -> dict:
    """Run (or resume) a study to completion; return its status summary."""
    from optuna.storages import fail_stale_trials
    from optuna.trial import TrialState

    if workers < 1:
        raise UserInputError(f"--workers must be >= 1 (local worker processes), got {workers}")
    if trials is not None and trials < 1:
        raise UserInputError(f"--trials must be >= 1 (trials of a search study), got {trials}")
    spec = load_spec(name, profile)
    if overrides:
        spec.overrides = list(spec.overrides) + list(overrides)
    check_points(spec)  # bad input: one line, before any store, run or worker exists
    url = storage or sweep_storage.default_storage_url()
    journal = sweep_storage.is_journal(url)
    st = open_storage(url, spec)
    study = create_study(spec, st)  # once, in the parent (concurrent creation of a new RDB store races)
    tracking.experiment_id(spec.experiment)  # create the MLflow store here: workers racing to migrate it fail
    if spec.kind == "search":
        baseline_tracking(spec)  # fail early, in one line, before any worker starts
    if spec.kind == "map" and not spec.stand_in:
        check_reuses(spec)  # its reused teachers in this store, or it would train them again
    recover(study, spec, journal, progress)  # a previous parent or its workers were killed
    queued = enqueue_missing(study, spec, trials)
    if progress:
        into = f", exports into {spec.results}" if spec.results else ""
        print(f"study {spec.name}: {queued} trial(s) queued, {workers} worker(s), storage {tracking.redact(url)}"
              f"{into}", flush=True)
    env = {k: v for k, v in os.environ.items() if k in ("IDH_DATA_DIR", "MLFLOW_TRACKING_URI", "HOME")}
    ctx = mp.get_context("spawn")
    beaten: set[int] = set()
    while True:
        procs = [ctx.Process(target=_worker, args=(spec.path, profile, url, env, spec.overrides, w, os.getpid()))
                 for w in range(workers)]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
        recover(study, spec, journal, progress)  # a worker on this machine died mid-trial: re-queued at once
        running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
        if not running and not study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
            break
        if running and journal:  # another live `lab sweep` of this study, or a trial popped by a dying worker
            time.sleep(5.0)
        elif running:  # PostgreSQL, a worker on another machine: wait out the grace period, then re-queue
            study_id = st.get_study_id_from_name(spec.name)
            for t in running:  # one beat each: a trial killed before its first heartbeat would never go stale
                if t.number not in beaten:
                    st.record_heartbeat(st.get_trial_id_from_study_id_trial_number(study_id, t.number))
                    beaten.add(t.number)
            time.sleep(float(spec.fault.get("grace_s", 180)) + 1)
            fail_stale_trials(study)
    sweep_storage.close_orphan_runs(study, spec.name, spec.experiment)
    return status(spec.name, url, spec)


def status(name: str, storage: str | None = None, spec: StudySpec | None = None) -> dict:
    """Trials (params, state, value, seeds done) and the best trial."""
    import optuna

    spec = spec or load_spec(name)
    url = storage or sweep_storage.default_storage_url()
    not_started = UserInputError(f"study {spec.name!r} has not been started in {tracking.redact(url)}; "
                                 f"run `lab sweep --study {spec.name}`")
    if sweep_storage.is_journal(url) and not os.path.exists(url):  # reading must not create the journal
        raise not_started
    st = open_storage(url, spec)
    try:
        study = optuna.load_study(study_name=spec.name, storage=st)
    except KeyError:
        raise not_started from None
    if spec.kind == "map":
        return map_status(spec, study)
    key, rows = stage_key(spec), []
    for t in study.get_trials(deepcopy=False):
        if t.user_attrs.get("skipped"):
            continue
        rows.append({"trial": t.number, "state": t.state.name, "params": dict(t.params), "value": t.value,
                     "seeds_done": t.user_attrs.get("seeds_done", []), "retry_of": t.system_attrs.get("failed_trial"),
                     "failure": t.user_attrs.get("failure"),
                     # done under other student-stage settings: not counted, its point queued again (stage_key)
                     "superseded": t.user_attrs.get(STAGE_KEY, "") != key})
    complete = [r for r in rows if r["state"] == "COMPLETE" and not r["superseded"]]
    best = max(complete, key=lambda r: r["value"]) if complete else None
    return {"study": spec.name, "trials": rows, "best": best}


def format_status(s: dict) -> str:
    """The status table: one row per trial, columns as wide as their widest cell, two spaces between (a map's:
    one row per point, ``format_map_status``)."""
    if s.get("kind") == "map":
        return format_map_status(s)
    seeds = [str(r["seeds_done"]) for r in s["trials"]]
    width = max([len("seeds done"), *map(len, seeds)])
    lines = [f"study {s['study']}", f"{'trial':>5}  {'state':<9}{'value':>12}  {'seeds done':<{width}}  params"]
    for r, done in zip(s["trials"], seeds):
        value = "-" if r["value"] is None else f"{r['value']:.4f}"
        params = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in r["params"].items())
        note = "  (superseded: done under other student settings)" if r.get("superseded") else ""
        lines.append(f"{r['trial']:>5}  {r['state']:<9}{value:>12}  {done:<{width}}  {params}{note}")
    b = s["best"]
    lines.append(f"best: trial {b['trial']} value {b['value']:.4f} {b['params']}" if b else "best: none yet")
    return "\n".join(lines)
