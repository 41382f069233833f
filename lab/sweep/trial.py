"""One trial: train (or reuse) each of its seeds as an MLflow child run, report and prune, fail in one line."""

from __future__ import annotations

from lab.config.io import config_hash
from lab.store import tracking
from lab.store.run_record import (CONFIG_HASH_TAG, CONFIG_TAG, FAILURE_TAG, KIND_TAG, PARAM_TAG_PREFIX,
                                  PARAMS_HASH_TAG, SEED_TAG, STUDY_TAG, TRIAL_PARENT_TAG, TRIAL_TAG)
from lab.sweep import storage as sweep_storage
from lab.sweep.objective import _seed_metrics, params_hash, score, suggest
from lab.sweep.spec import EFFICIENCY_TERMS, StudySpec
from reports.paper_values import CONVERGED_WINDOW
from lab.sweep.stand_in import STAND_IN_SECONDS, stand_in_train
from lab.sweep.student_stage import export_missing, run_student_stage
from lab.training.heartbeat import Heartbeat
from trainers.errors import first_line

# iterations between a training's or a distillation's progress lines in the sweep's log (each line names its trial
# and seed; at the cpu profile's 4-5 s an iteration, one every ~1.5 minutes)
PROGRESS_EVERY = 20


def _heartbeat(trial, seed: int) -> Heartbeat:
    return Heartbeat(f"trial {trial.number} seed {seed}: ", PROGRESS_EVERY)


def _find_child(spec: StudySpec, phash: str, seed: int) -> str | None:
    c = tracking.client()
    exp = c.get_experiment_by_name(spec.experiment)
    if exp is None:
        return None
    runs = c.search_runs([exp.experiment_id], f"tags.`{STUDY_TAG}` = '{spec.name}' and tags.`{PARAMS_HASH_TAG}` = '{phash}'"
                         f" and tags.`{SEED_TAG}` = '{seed}' and tags.`{KIND_TAG}` != 'student'"
                         " and attributes.status = 'FINISHED'", max_results=1)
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
    free = [r for r in runs if STUDY_TAG not in r.data.tags]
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


def start_trial(trial, taken_over: list[int] | None, lease: sweep_storage.WorkerLease | None) -> None:
    """A trial's first steps in a worker (a search, grid or map trial alike): one Optuna queued for another worker
    is skipped (pruned), the worker's lease is written into it, and it must still be RUNNING."""
    import optuna

    if not trial.user_attrs.get("queued"):
        trial.set_user_attr("skipped", True)
        raise optuna.TrialPruned("no queued trial left (another worker took the last one)")
    if lease is not None:
        lease.claim(trial)
    _check_not_taken_over(trial, taken_over)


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

    start_trial(trial, taken_over, lease)
    point = suggest(trial, spec)
    phash = params_hash(spec, point)
    trial.set_user_attr("params_hash", phash)
    c = tracking.client()
    exp = tracking.experiment_id(spec.experiment)
    tags = {STUDY_TAG: spec.name, TRIAL_TAG: str(trial.number), PARAMS_HASH_TAG: phash,
            **{PARAM_TAG_PREFIX + k: str(v) for k, v in point.items()}}
    parent = c.create_run(exp, run_name=f"{spec.name}-trial{trial.number}",
                          tags={**tags, KIND_TAG: "trial"}).info.run_id
    overrides = list(spec.overrides)
    if "alpha_dyn" in point:
        overrides += [f"idh.alpha_dyn={point['alpha_dyn']}", f"idh.w_dyn={point['w_dyn']}"]
    last_k = int(spec.objective.get("last_k", CONVERGED_WINDOW))
    terms = spec.objective.get("efficiency_terms", EFFICIENCY_TERMS)
    metrics = []
    try:
        for i, seed in enumerate(spec.seeds):
            _check_not_taken_over(trial, taken_over)
            child = _find_child(spec, phash, seed)
            child_tags = {**tags, SEED_TAG: str(seed), "mlflow.parentRunId": parent, TRIAL_PARENT_TAG: parent}
            if child is None:
                cfg = resolve(point["config"], spec.profile, seed, overrides)
                if spec.stand_in:  # a study's plumbing under test: no env step (lab/sweep/stand_in.py)
                    child = stand_in_train(cfg, spec.experiment, child_tags,
                                           float(spec.trainer.get("seconds", STAND_IN_SECONDS)), terms)
                elif (child := _reusable_run(cfg, spec)) is not None:  # trained outside any study: it joins this one
                    for key, value in child_tags.items():
                        c.set_tag(child, key, value)
                    print(f"trial {trial.number}: seed {seed} reuses run {child} (the same setup, trained outside "
                          f"the study)", flush=True)
                else:
                    from lab.training.train import train

                    child = train(cfg, console=False, tags=child_tags, heartbeat=_heartbeat(trial, seed))
            if not spec.stand_in:  # the teacher's export now; the seed's student, verdict, robot logs (student_stage.py)
                # with a student stage, the teacher is exported again beside its robot logs: its GIF is rendered then
                export_missing([child], spec, video=spec.student is None)
                if spec.student is not None:
                    _check_not_taken_over(trial, taken_over)
                    run_student_stage(child, spec, child_tags, heartbeat=_heartbeat(trial, seed))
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
        c.set_tag(parent, FAILURE_TAG, reason)
        c.set_terminated(parent, "FAILED")
        print(f"trial {trial.number} failed: {reason}", flush=True)
        raise
    _check_not_taken_over(trial, taken_over)
    value = score(metrics, spec, base_track)
    c.log_metric(parent, "sweep/score", value)
    c.set_terminated(parent, "FINISHED")
    return value
