"""The Optuna study of a spec: its storage, sampler and pruner, and the trials still to queue."""

from __future__ import annotations

from lab.sweep import storage as sweep_storage
from lab.sweep.spec import StudySpec
from trainers.student.dagger import ADDED_DAGGER_FIELDS  # kept out of stage_key at their old values

def open_storage(url: str | None, spec: StudySpec):
    """The study's Optuna storage (``lab.sweep.storage``) with the study file's fault settings."""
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

    if spec.kind == "map":  # multi-objective, every value minimized, walking a constraint (lab/sweep/map_design.py)
        from lab.sweep.map_design import OBJECTIVES

        # every trial is queued with its params: the sampler proposes nothing
        return optuna.create_study(study_name=spec.name, storage=storage, directions=["minimize"] * len(OBJECTIVES),
                                   sampler=optuna.samplers.NSGAIISampler(seed=spec.seed * 1000 + worker),
                                   load_if_exists=True)
    return optuna.create_study(study_name=spec.name, storage=storage, direction="maximize",
                               sampler=_sampler(spec, worker), pruner=_pruner(spec), load_if_exists=True)


STAGE_KEY = "stage_key"  # a trial's user attr: the student-stage settings it was queued under (``stage_key``)


def stage_key(spec: StudySpec) -> str:
    """A hash of the settings a seed's student stage runs under (the resolved DAgger settings, ``[student]``'s
    evaluation settings, but ``ADDED_DAGGER_FIELDS`` at their old values; lab/sweep/student_stage.py); "" for a
    study without one. A trial done under another key
    (the study file's ``[student]`` or `lab distill`'s defaults changed since) does not count as done: its point
    is queued again, and the rerun reuses its teachers and makes the students anew."""
    if spec.student is None or spec.stand_in:
        return ""
    import dataclasses
    import hashlib
    import json

    from lab.sweep.student_stage import STUDENT_DEFAULTS, setting
    from lab.training.distill import dagger_config

    dagger = {k: v for k, v in dataclasses.asdict(dagger_config(setting(spec, "distill"))).items()
              if k not in ADDED_DAGGER_FIELDS or ADDED_DAGGER_FIELDS[k] != v}
    settings = {"distill": dagger,
                **{k: setting(spec, k) for k in STUDENT_DEFAULTS if k != "distill"}}
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:12]


def enqueue_missing(study, spec: StudySpec, trials: int | None) -> int:
    """Queue the trials still needed (failed ones and ones done under another ``stage_key`` do not count);
    return how many were queued."""
    from optuna.trial import TrialState

    key = stage_key(spec)
    alive = [t for t in study.get_trials(deepcopy=False) if t.state != TrialState.FAIL
             and not t.user_attrs.get("skipped") and t.user_attrs.get(STAGE_KEY, "") == key]
    attrs = {"queued": True, STAGE_KEY: key}
    if spec.kind == "map":  # one trial per (point, seed), keyed by its fixed params
        from lab.sweep.map_design import map_trials

        def key(params: dict) -> tuple:
            return (float(params["alpha_dyn"]), float(params["w_dyn"]), bool(params["head"]), int(params["seed"]))

        have = {key(t.params or t.system_attrs.get("fixed_params", {})) for t in alive
                if (t.params or t.system_attrs.get("fixed_params"))}
        todo = [(p, s) for p, s in map_trials(spec) if key(p.params(s)) not in have]
        for p, s in todo:
            study.enqueue_trial(p.params(s), user_attrs=attrs)
        return len(todo)
    if spec.kind == "grid":  # a WAITING trial has no params yet: its point is in its fixed_params
        have = {t.params.get("config", t.system_attrs.get("fixed_params", {}).get("config")) for t in alive}
        todo = [p for p in spec.points if p not in have]
        for p in todo:
            study.enqueue_trial({"config": p}, user_attrs=attrs)
        return len(todo)
    need = max(0, (trials or spec.trials) - len(alive))
    for _ in range(need):
        study.enqueue_trial({}, user_attrs=attrs)
    return need
