"""`lab sweep`: Optuna studies over the ID head's coefficients and seeds, local or distributed, crash-safe.

A study is a TOML file in ``studies/`` (see ``studies/dyn_coeffs.toml``). The parent process creates
the study once and enqueues exactly the trials still missing (N for a search, one per point for a
grid), then runs K worker processes; each takes queued trials until none is left. A trial trains
every seed of the study as one MLflow child run under a parent run for the trial (tags idh.study,
idh.trial, idh.params_hash), reports the running mean score after each seed (pruning), and returns the
mean score. Fault tolerance: Optuna heartbeats; a trial whose worker died is failed after the grace
period and re-queued with the same params (Optuna's RetryHeartbeatStaleTrialCallback); its finished seeds are found in
MLflow by (study, params hash, seed) and not trained again. A diverged training fails its trial and
the study goes on. Re-running the same command resumes the study.

Storage (``lab.sweep_storage``): default the journal file ``<data>/optuna/journal.log`` (one machine;
a dead worker is told by its free lease lock and its trial re-queued at once), or ``--storage
postgresql://...`` for several machines, each running the same command against it (heartbeats).
Workers end with their parent, however it dies.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing as mp
import os
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from lab import sweep_storage
from lab import tracking
from lab.config.io import config_hash
from lab.run_record import CONFIG_HASH_TAG, CONFIG_TAG, KIND_TAG, SEED_TAG, TAG
from lab.config.schema import experiment_name
from lab.paths import PROJECT_ROOT
from trainers.errors import UserInputError, first_line
from trainers.names import episode_sum_key

STUDIES_DIR = PROJECT_ROOT / "studies"


@dataclass
class StudySpec:
    name: str
    base_config: str
    profile: str
    seeds: list[int]
    kind: str = "search"
    trials: int = 10
    points: list[str] = field(default_factory=list)
    sampler: str = "tpe"
    seed: int = 0
    space: dict = field(default_factory=dict)
    objective: dict = field(default_factory=dict)
    pruner: dict = field(default_factory=dict)
    fault: dict = field(default_factory=dict)
    overrides: list[str] = field(default_factory=list)  # --set assignments for every training
    description: str = ""
    path: str = ""


def study_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml":
        if not p.is_file():
            raise UserInputError(f"study file {name_or_path!r} does not exist")
        return p
    p = STUDIES_DIR / f"{name_or_path}.toml"
    if not p.is_file():
        known = ", ".join(sorted(f.stem for f in STUDIES_DIR.glob("*.toml"))) or "none"
        raise UserInputError(f"unknown study {name_or_path!r}; known: {known} (files in {STUDIES_DIR})")
    return p


def load_spec(name_or_path: str, profile: str | None = None) -> StudySpec:
    """Parse and check a study file; UserInputError with one line for any problem."""
    from lab.config.presets import CONFIGURATIONS, PROFILES

    path = study_path(name_or_path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"study file {path}: invalid TOML ({exc})") from None
    known = set(StudySpec.__dataclass_fields__) - {"path"}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise UserInputError(f"study file {path}: unknown key(s) {', '.join(unknown)}")
    missing = [k for k in ("name", "base_config", "profile", "seeds") if k not in raw]
    if missing:
        raise UserInputError(f"study file {path}: missing {', '.join(missing)}")
    _check_tables(raw, path)
    spec = StudySpec(**raw, path=str(path))
    if profile:
        spec.profile = profile
    if spec.kind not in ("search", "grid"):
        raise UserInputError(f"study file {path}: kind must be search or grid, got {spec.kind!r}")
    if spec.profile not in PROFILES:
        raise UserInputError(f"study file {path}: unknown profile {spec.profile!r}")
    for c in [spec.base_config, *spec.points]:
        if c not in CONFIGURATIONS:
            raise UserInputError(f"study file {path}: unknown configuration {c!r}")
    if not spec.seeds or not all(isinstance(s, int) for s in spec.seeds):
        raise UserInputError(f"study file {path}: seeds must be a non-empty list of integers")
    if spec.kind == "grid" and not spec.points:
        raise UserInputError(f"study file {path}: a grid study needs points")
    if spec.kind == "search":
        for key in ("alpha_dyn", "w_dyn"):
            r = spec.space.get(key, [0.0, 0.0])
            if not (isinstance(r, list) and len(r) == 2 and all(_is_number(v) for v in r)):
                raise UserInputError(f"study file {path}: space.{key} must be a range [low, high], got {r!r}")
        lo, hi = spec.space.get("w_dyn", [-1e-1, -1e-4])
        if not (lo < hi < 0):
            raise UserInputError(f"study file {path}: space.w_dyn must be [low, high] with low < high < 0")
        a_lo, a_hi = spec.space.get("alpha_dyn", [1e-5, 1e-2])
        if not (0 < a_lo < a_hi):
            raise UserInputError(f"study file {path}: space.alpha_dyn must be [low, high] with 0 < low < high")
    return spec


# The keys each table of a study file may hold and the type of each value (see studies/dyn_coeffs.toml).
TABLE_KEYS: dict[str, dict[str, tuple[type, ...]]] = {
    "space": {"alpha_dyn": (list,), "w_dyn": (list,), "alpha_zero_share": (bool,)},
    "objective": {"efficiency_terms": (list,), "tracking_tolerance": (int, float), "baseline_tracking": (int, float, str),
                  "last_k": (int,)},
    "pruner": {"kind": (str,), "warmup_seeds": (int,), "startup_trials": (int,)},
    "fault": {"heartbeat_s": (int,), "grace_s": (int,), "max_retry": (int,)},
}


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_tables(raw: dict, path: Path) -> None:
    """Unknown keys and wrongly typed values in a study file's tables: UserInputError naming the key."""
    for table, keys in TABLE_KEYS.items():
        given = raw.get(table, {})
        if not isinstance(given, dict):
            raise UserInputError(f"study file {path}: [{table}] must be a table, got {given!r}")
        for key, value in given.items():
            if key not in keys:
                raise UserInputError(f"study file {path}: unknown key {table}.{key}; known: {', '.join(keys)}")
            types = keys[key]
            if not isinstance(value, types) or (bool not in types and isinstance(value, bool)) \
                    or (isinstance(value, float) and not math.isfinite(value)):
                want = " or ".join(t.__name__ for t in types)
                raise UserInputError(f"study file {path}: {table}.{key} must be {want}, got {value!r}")
    if raw.get("objective", {}).get("baseline_tracking", "auto") not in ("auto",) and \
            isinstance(raw["objective"]["baseline_tracking"], str):
        raise UserInputError(f"study file {path}: objective.baseline_tracking must be \"auto\" or a number")
    if raw.get("pruner", {}).get("kind", "median") not in ("median", "none"):
        raise UserInputError(f"study file {path}: pruner.kind must be median or none, got {raw['pruner']['kind']!r}")


# ------------------------------------------------------------------------------------------ storage
def open_storage(url: str | None, spec: StudySpec):
    """The study's Optuna storage (``lab.sweep_storage``) with the study file's fault settings."""
    f = spec.fault
    return sweep_storage.open_storage(url, int(f.get("heartbeat_s", 60)), int(f.get("grace_s", 180)),
                                int(f.get("max_retry", 3)))


def _sampler(spec: StudySpec, worker: int = 0):
    """The study's sampler; each worker seeds its own (same seed in every process would propose equal params)."""
    import optuna

    seed = spec.seed * 1000 + worker
    if spec.sampler == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=5)


def _pruner(spec: StudySpec):
    import optuna

    p = spec.pruner
    if p.get("kind", "median") == "none" or spec.kind == "grid":
        return optuna.pruners.NopPruner()
    return optuna.pruners.MedianPruner(n_startup_trials=int(p.get("startup_trials", 4)),
                                       n_warmup_steps=int(p.get("warmup_seeds", 1)))


def create_study(spec: StudySpec, storage, worker: int = 0):
    import optuna

    return optuna.create_study(study_name=spec.name, storage=storage, direction="maximize",
                               sampler=_sampler(spec, worker), pruner=_pruner(spec), load_if_exists=True)


def enqueue_missing(study, spec: StudySpec, trials: int | None) -> int:
    """Queue the trials still needed (failed ones do not count); return how many were queued."""
    from optuna.trial import TrialState

    alive = [t for t in study.get_trials(deepcopy=False) if t.state != TrialState.FAIL
             and not t.user_attrs.get("skipped")]
    if spec.kind == "grid":  # a WAITING trial has no params yet: its point is in its fixed_params
        have = {t.params.get("config", t.system_attrs.get("fixed_params", {}).get("config")) for t in alive}
        todo = [p for p in spec.points if p not in have]
        for p in todo:
            study.enqueue_trial({"config": p}, user_attrs={"queued": True})
        return len(todo)
    need = max(0, (trials or spec.trials) - len(alive))
    for _ in range(need):
        study.enqueue_trial({}, user_attrs={"queued": True})
    return need


# -------------------------------------------------------------------------------------- objective
def suggest(trial, spec: StudySpec) -> dict:
    """The trial's configuration name and ID-head coefficients."""
    if spec.kind == "grid":
        return {"config": trial.suggest_categorical("config", spec.points)}
    space = spec.space
    a_lo, a_hi = space.get("alpha_dyn", [1e-5, 1e-2])
    w_lo, w_hi = space.get("w_dyn", [-1e-1, -1e-4])
    alpha = 0.0
    if not space.get("alpha_zero_share", True) or trial.suggest_categorical("alpha_mode", ["zero", "log"]) == "log":
        alpha = trial.suggest_float("alpha_dyn", a_lo, a_hi, log=True)
    w = -trial.suggest_float("neg_w_dyn", -w_hi, -w_lo, log=True)
    return {"config": spec.base_config, "alpha_dyn": alpha, "w_dyn": w}


def check_points(spec: StudySpec) -> None:
    """Resolve every configuration the study can train, with its --set: each grid point, or a search's base
    configuration at the corners of its space (and alpha_dyn = 0 where it samples zero); check the robot files
    once. UserInputError with one line naming the study and the configuration."""
    from lab.config.presets import resolve

    if spec.kind == "grid":
        points = [(p, []) for p in spec.points]
    else:
        space = spec.space
        alphas = ([0.0] if space.get("alpha_zero_share", True) else []) + list(space.get("alpha_dyn", [1e-5, 1e-2]))
        points = [(spec.base_config, [f"idh.alpha_dyn={a}", f"idh.w_dyn={w}"])
                  for a in alphas for w in space.get("w_dyn", [-1e-1, -1e-4])]
    cfg = None
    for config, coefficients in points:
        try:
            cfg = resolve(config, spec.profile, spec.seeds[0], list(spec.overrides) + coefficients)
        except UserInputError as exc:
            raise UserInputError(f"study {spec.name} ({config}): {exc}") from None
    if cfg is not None:
        cfg.env.check_files()


def params_hash(spec: StudySpec, point: dict) -> str:
    return hashlib.sha256(json.dumps({"study": spec.name, **point}, sort_keys=True).encode()).hexdigest()[:16]


def _seed_metrics(run_id: str, last_k: int, terms: list[str]) -> dict[str, float]:
    c = tracking.client()
    out = {}
    for term in ["tracking_lin_vel", *terms]:
        hist = sorted(c.get_metric_history(run_id, episode_sum_key(term)), key=lambda m: m.step)[-last_k:]
        out[term] = sum(m.value for m in hist) / len(hist) if hist else math.nan
    return out


def score(metrics: list[dict[str, float]], spec: StudySpec, baseline_tracking: float) -> float:
    """efficiency - 1000 * max(0, (1 - tol) * baseline_tracking - tracking), means over the seeds given."""
    obj = spec.objective
    terms = obj.get("efficiency_terms", ["power", "action_rate", "torques"])
    efficiency = sum(sum(m[t] for t in terms) for m in metrics) / len(metrics)
    tracking_mean = sum(m["tracking_lin_vel"] for m in metrics) / len(metrics)
    shortfall = max(0.0, (1 - float(obj.get("tracking_tolerance", 0.05))) * baseline_tracking - tracking_mean)
    return efficiency - 1000.0 * shortfall


def baseline_tracking(spec: StudySpec) -> float:
    value = spec.objective.get("baseline_tracking", "auto")
    if value != "auto":
        return float(value)
    c = tracking.client()
    exp = c.get_experiment_by_name(experiment_name(spec.profile))
    runs = c.search_runs([exp.experiment_id], "tags.`idh.config` = 'baseline' and attributes.status = 'FINISHED'") \
        if exp else []
    if not runs:
        raise UserInputError(f"study {spec.name}: baseline_tracking = \"auto\" needs finished baseline runs of profile "
                             f"{spec.profile}; run `make baseline PROFILE={spec.profile}` first or set a number")
    last_k = int(spec.objective.get("last_k", 50))
    vals = [_seed_metrics(r.info.run_id, last_k, [])["tracking_lin_vel"] for r in runs]
    return sum(vals) / len(vals)


def _find_child(spec: StudySpec, phash: str, seed: int) -> str | None:
    c = tracking.client()
    exp = c.get_experiment_by_name(experiment_name(spec.profile))
    if exp is None:
        return None
    runs = c.search_runs([exp.experiment_id], f"tags.`idh.study` = '{spec.name}' and tags.`idh.params_hash` = '{phash}'"
                         f" and tags.`idh.seed` = '{seed}' and attributes.status = 'FINISHED'", max_results=1)
    return runs[0].info.run_id if runs else None


def _reusable_run(cfg, spec: StudySpec) -> str | None:
    """A FINISHED teacher of exactly this setup and seed trained outside any study (e.g. by `make with_aux`):
    the same configuration, seed and config hash (every key but the seed and names, lab/config/io.py)."""
    c = tracking.client()
    exp = c.get_experiment_by_name(cfg.run.experiment)
    if exp is None:
        return None
    runs = c.search_runs([exp.experiment_id], f"tags.`{CONFIG_TAG}` = '{cfg.run.config}' and tags.`{SEED_TAG}` = "
                         f"'{cfg.run.seed}' and tags.`{CONFIG_HASH_TAG}` = '{config_hash(cfg)}' and tags.`{KIND_TAG}` "
                         f"= 'teacher' and attributes.status = 'FINISHED'", max_results=50)
    free = [r for r in runs if TAG + "study" not in r.data.tags]
    return free[0].info.run_id if free else None


class TrialTakenOver(RuntimeError):
    """This worker's trial was failed as stale by another process (its heartbeat lapsed) and re-queued."""


def _still_running(trial) -> bool:
    """Whether ``trial`` is still RUNNING in the study's storage (another worker may have failed it as stale)."""
    from optuna.trial import TrialState

    return any(t.number == trial.number for t in trial.study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)))


def _taken_over_error(trial, taken_over: list[int] | None) -> TrialTakenOver:
    if taken_over is not None:
        taken_over.append(trial.number)
    return TrialTakenOver(f"trial {trial.number} was failed as stale by another worker (heartbeat lapsed "
                          "longer than fault.grace_s); its retry takes over and reuses the finished seeds")


def _check_not_taken_over(trial, taken_over: list[int] | None) -> None:
    if not _still_running(trial):
        raise _taken_over_error(trial, taken_over)


def run_trial(trial, spec: StudySpec, base_track: float, taken_over: list[int] | None = None,
              lease: sweep_storage.WorkerLease | None = None) -> float:
    """Train (or reuse) every seed of one trial; return its score.

    Before each seed and before returning, the trial must still be RUNNING: a live worker whose
    heartbeat lapsed past the grace period has had its trial failed and re-queued by another process,
    and training on would duplicate the retry's work; then ``TrialTakenOver`` is raised and the
    trial's number appended to ``taken_over``. ``lease`` (the worker's) is written into the trial first, so
    a parent can tell when this worker has died.
    """
    import optuna

    from lab.config.presets import resolve
    from lab.train import train

    if not trial.user_attrs.get("queued"):
        trial.set_user_attr("skipped", True)
        raise optuna.TrialPruned("no queued trial left (another worker took the last one)")
    if lease is not None:
        lease.claim(trial)
    _check_not_taken_over(trial, taken_over)
    point = suggest(trial, spec)
    phash = params_hash(spec, point)
    trial.set_user_attr("params_hash", phash)
    c = tracking.client()
    exp = tracking.experiment_id(experiment_name(spec.profile))
    tags = {TAG + "study": spec.name, TAG + "trial": str(trial.number), TAG + "params_hash": phash,
            **{TAG + "param." + k: str(v) for k, v in point.items()}}
    parent = c.create_run(exp, run_name=f"{spec.name}-trial{trial.number}",
                          tags={**tags, TAG + "kind": "trial"}).info.run_id
    overrides = list(spec.overrides)
    if "alpha_dyn" in point:
        overrides += [f"idh.alpha_dyn={point['alpha_dyn']}", f"idh.w_dyn={point['w_dyn']}"]
    last_k = int(spec.objective.get("last_k", 50))
    terms = spec.objective.get("efficiency_terms", ["power", "action_rate", "torques"])
    metrics = []
    try:
        for i, seed in enumerate(spec.seeds):
            _check_not_taken_over(trial, taken_over)
            child = _find_child(spec, phash, seed)
            if child is None:
                cfg = resolve(point["config"], spec.profile, seed, overrides)
                child = _reusable_run(cfg, spec)
                child_tags = {**tags, TAG + "seed": str(seed), "mlflow.parentRunId": parent, TAG + "trial_parent": parent}
                if child is not None:  # trained already, outside any study: it joins this one instead of a rerun
                    for key, value in child_tags.items():
                        c.set_tag(child, key, value)
                    print(f"trial {trial.number}: seed {seed} reuses run {child} (the same setup, trained outside "
                          f"the study)", flush=True)
                else:
                    child = train(cfg, console=False, tags=child_tags)
            metrics.append(_seed_metrics(child, last_k, terms))
            trial.set_user_attr("seeds_done", spec.seeds[:i + 1])
            running = score(metrics, spec, base_track)
            trial.report(running, step=i)
            if trial.should_prune():
                raise optuna.TrialPruned(f"pruned after seed {seed}: running score {running:.4f}")
    except (TrialTakenOver, optuna.TrialPruned):
        c.set_terminated(parent, "KILLED")
        raise
    except optuna.exceptions.UpdateFinishedTrialError:  # a write to the trial after another process failed it
        c.set_terminated(parent, "KILLED")
        raise _taken_over_error(trial, taken_over) from None
    except Exception as exc:  # divergence (TrainingDivergedError) or any other error: this trial FAILED, why in one line
        reason = first_line(exc, 500)
        trial.set_user_attr("failure", reason)
        c.set_tag(parent, TAG + "failure", reason)
        c.set_terminated(parent, "FAILED")
        print(f"trial {trial.number} failed: {reason}", flush=True)
        raise
    _check_not_taken_over(trial, taken_over)
    value = score(metrics, spec, base_track)
    c.log_metric(parent, "sweep/score", value)
    c.set_terminated(parent, "FINISHED")
    return value


def _worker(spec_path: str, profile: str | None, url: str, env: dict, overrides: list[str], worker: int,
            parent_pid: int) -> None:
    """A worker process: take queued trials until none is left; dies with its parent."""
    sweep_storage.die_with_parent(parent_pid)
    os.environ.update(env)
    import torch

    from trainers.ppo.idh_ppo import TrainingDivergedError

    torch.set_num_threads(1)
    lease = sweep_storage.WorkerLease()
    spec = load_spec(spec_path, profile)
    spec.overrides = list(overrides)
    study = create_study(spec, open_storage(url, spec), worker + 1 + os.getpid() % 997 * 10)
    base_track = baseline_tracking(spec) if spec.kind == "search" else 0.0
    from optuna.trial import TrialState

    taken_over: list[int] = []
    while study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
        # any error fails only its trial (run_trial prints why; `lab sweep status` shows it) and the worker goes on
        try:
            study.optimize(lambda t: run_trial(t, spec, base_track, taken_over, lease), n_trials=1,
                           catch=(TrainingDivergedError, Exception))
        except ValueError:  # Optuna cannot tell a trial another process already failed
            if not taken_over:
                raise
            print(f"worker {worker}: trial {taken_over.pop()} was taken over by its retry", flush=True)


def recover(study, spec: StudySpec, journal: bool, progress: bool = True) -> list[int]:
    """Fail and re-queue the trials whose workers died; end their MLflow runs KILLED; return the trials."""
    reaped = sweep_storage.reap_orphans(study, journal, int(spec.fault.get("max_retry", 3)))
    closed = sweep_storage.close_orphan_runs(study, spec.name, experiment_name(spec.profile))
    if progress and (reaped or closed):
        print(f"study {spec.name}: trial(s) {reaped} lost their worker and were re-queued; {closed} MLflow run(s) "
              "ended KILLED", flush=True)
    return reaped


def sweep(name: str, storage: str | None = None, workers: int = 1, trials: int | None = None,
          profile: str | None = None, overrides: list[str] | None = None, progress: bool = True) -> dict:
    """Run (or resume) a study to completion; return its status summary."""
    from optuna.storages import fail_stale_trials
    from optuna.trial import TrialState

    spec = load_spec(name, profile)
    if overrides:
        spec.overrides = list(spec.overrides) + list(overrides)
    check_points(spec)  # bad input: one line, before any store, run or worker exists
    url = storage or sweep_storage.default_storage_url()
    journal = sweep_storage.is_journal(url)
    st = open_storage(url, spec)
    study = create_study(spec, st)  # once, in the parent (concurrent creation of a new RDB store races)
    tracking.experiment_id(experiment_name(spec.profile))  # create the MLflow store here: workers racing to migrate it fail
    if spec.kind == "search":
        baseline_tracking(spec)  # fail early, in one line, before any worker starts
    recover(study, spec, journal, progress)  # a previous parent or its workers were killed
    queued = enqueue_missing(study, spec, trials)
    if progress:
        print(f"study {spec.name}: {queued} trial(s) queued, {workers} worker(s), storage {tracking.redact(url)}",
              flush=True)
    env = {k: v for k, v in os.environ.items() if k in ("IDH_DATA_DIR", "MLFLOW_TRACKING_URI", "HOME")}
    ctx = mp.get_context("spawn")
    beaten: set[int] = set()
    while True:
        procs = [ctx.Process(target=_worker, args=(spec.path, profile, url, env, spec.overrides, w, os.getpid()))
                 for w in range(max(1, workers))]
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
    sweep_storage.close_orphan_runs(study, spec.name, experiment_name(spec.profile))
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
    rows = []
    for t in study.get_trials(deepcopy=False):
        if t.user_attrs.get("skipped"):
            continue
        rows.append({"trial": t.number, "state": t.state.name, "params": dict(t.params), "value": t.value,
                     "seeds_done": t.user_attrs.get("seeds_done", []), "retry_of": t.system_attrs.get("failed_trial"),
                     "failure": t.user_attrs.get("failure")})
    complete = [r for r in rows if r["state"] == "COMPLETE"]
    best = max(complete, key=lambda r: r["value"]) if complete else None
    return {"study": spec.name, "trials": rows, "best": best}


def format_status(s: dict) -> str:
    """The status table: one row per trial, columns as wide as their widest cell, two spaces between."""
    seeds = [str(r["seeds_done"]) for r in s["trials"]]
    width = max([len("seeds done"), *map(len, seeds)])
    lines = [f"study {s['study']}", f"{'trial':>5}  {'state':<9}{'value':>12}  {'seeds done':<{width}}  params"]
    for r, done in zip(s["trials"], seeds):
        value = "-" if r["value"] is None else f"{r['value']:.4f}"
        params = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in r["params"].items())
        lines.append(f"{r['trial']:>5}  {r['state']:<9}{value:>12}  {done:<{width}}  {params}")
    b = s["best"]
    lines.append(f"best: trial {b['trial']} value {b['value']:.4f} {b['params']}" if b else "best: none yet")
    return "\n".join(lines)
