"""What a training run records about itself in MLflow and reads back: tag names, git SHA, package versions,
the resolved config, and which checkpoint is the run's policy.

Tags (prefix ``idh.``): config, seed, profile, git_sha, config_hash, kind (teacher / adaptation / student), local_dir
(the working folder with checkpoints and resolved.json), and ``selected_checkpoint`` (the checkpoint file
name that evaluation, distillation, export and reports use: the last one, or the one validation chose,
``run.select_checkpoint``) with ``selected_iteration`` and ``selected_by`` (why).
"""

from __future__ import annotations

import os
import subprocess
import sys
from importlib.metadata import version

from lab.store import tracking
from lab.config.io import from_json
from lab.config.schema import TrainConfig
from lab.store.paths import PROJECT_ROOT
from trainers.errors import UserInputError

TAG = "idh."
SELECTED_CHECKPOINT, SELECTED_ITERATION, SELECTED_BY = TAG + "selected_checkpoint", TAG + "selected_iteration", TAG + "selected_by"
WALKS = TAG + "walks"  # "yes" / "no": the end-of-run walk-check at the evaluation seeds
WALK_SEEDS_WALKED = "walk/seeds_walked"  # metric: the evaluation seeds at which the end-of-run check says it walks
TRACKING_RATIO = "student/tracking_ratio"  # metric: a student's protocol tracking over its teacher's (lab distill)
# metric: DAgger iterations a student ran (fewer than its param distill.iterations when validation stopped it)
ITERATIONS_RUN = "distill/iterations_run"
# metric: wall seconds of the teacher's adaptation before a student's run was created (0: none, or the teacher's
# stored adaptation loaded, whose run holds its own seconds under this key; absent: a student distilled before it
# was recorded), which the run's own time does not hold
ADAPTATION_SECONDS = "distill/adaptation_seconds"
SOURCE_RUN_ID = TAG + "source_run_id"  # on a run `lab results import` made: the exported run's id
# what every run is tagged with (lab/training/train.py, lab/training/distill.py), read by reports, `lab runs` and sweeps
CONFIG_TAG, SEED_TAG, PROFILE_TAG, KIND_TAG = TAG + "config", TAG + "seed", TAG + "profile", TAG + "kind"
GIT_SHA_TAG, CONFIG_HASH_TAG, FAILURE_TAG, TRIAL_TAG = TAG + "git_sha", TAG + "config_hash", TAG + "failure", TAG + "trial"
TEACHER_TAG, LOCAL_DIR_TAG = TAG + "teacher", TAG + "local_dir"  # a student's teacher run; a run's local folder
# a teacher's stored adaptation (lab/training/stored_adaptation.py): its run's kind, the tag of its key's hash, a
# student's tag naming the adaptation run it used, and the run's artifact (the adapted actor, the generator after it)
ADAPTATION_KIND, ADAPTATION_KEY_TAG, ADAPTATION_RUN_TAG = "adaptation", TAG + "adaptation_key", TAG + "adaptation_run"
ADAPTED_TEACHER = "adaptation/adapted_teacher.pt"
STOPPED_AT_TRACKING_TAG = TAG + "stopped_at_tracking"  # the iteration run.stop_at_tracking ended the run at
# sweeps: a trial's study, its point's hash, the trial's parent run (on each seed's child), its point's values
STUDY_TAG, PARAMS_HASH_TAG, TRIAL_PARENT_TAG, PARAM_TAG_PREFIX = (TAG + "study", TAG + "params_hash",
                                                                  TAG + "trial_parent", TAG + "param.")
PACKAGES = ("torch", "mujoco", "rsl-rl-lib", "numpy", "mlflow", "optuna", "rerun-sdk", "pandas", "idh-lab")


RESULTS_DIR = "results"  # committed runs (`lab results export`): data a study writes as it goes, not code


def git_sha() -> str:
    """HEAD of the project checkout, with '+dirty' when tracked files outside ``results/`` differ (a study
    exporting into results/ as it runs changes no code); 'unknown' outside git."""
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=PROJECT_ROOT, capture_output=True, text=True,
                             timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                f":(exclude){RESULTS_DIR}"], cwd=PROJECT_ROOT,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return sha + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def package_versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0]}
    for name in PACKAGES:
        try:
            out[name] = version(name)
        except Exception:  # noqa: BLE001 - a missing optional package is recorded as such
            out[name] = "not installed"
    return out


def load_run_config(run_id: str) -> tuple[TrainConfig, str]:
    """Resolved config and local dir of a training run; UserInputError if the id is not one."""
    run = tracking.get_run(run_id)
    local = run.data.tags.get(TAG + "local_dir")
    if run.data.tags.get(TAG + "kind") != "teacher" or not local:
        raise UserInputError(f"run {run_id!r} is not a training run made by `lab train`")
    path = os.path.join(local, "resolved.json")
    if not os.path.isfile(path):
        raise UserInputError(f"run {run_id!r}: its working folder {local} is gone; cannot resume it here")
    with open(path) as f:
        return from_json(f.read()), local


def selected_checkpoint_name(run_id: str) -> str | None:
    """The file name (model_<it>.pt) of the run's selected checkpoint, or None when the run has not chosen
    one (still training, or made before checkpoint selection)."""
    return tracking.get_run(run_id).data.tags.get(SELECTED_CHECKPOINT)


def store_id(source_id: str) -> str | None:
    """The current store's run for a run id: the run itself, or the one `lab results import` made of it, or None."""
    return present_run(tracking.client(), source_id)


def run_or_none(c, run_id: str):
    """The store's run ``run_id`` (``c``: an MLflow client), or None when it has none; only "no such run" means
    absent: a locked or unreachable store raises."""
    from mlflow.exceptions import MlflowException

    try:
        return c.get_run(run_id)
    except MlflowException as exc:
        if exc.error_code != "RESOURCE_DOES_NOT_EXIST":
            raise
        return None


def exported_id(run) -> str:
    """The id ``run`` (an MLflow run) has in results folders: the one it was imported from (tag
    ``idh.source_run_id``), else its own (module doc)."""
    return run.data.tags.get(SOURCE_RUN_ID, run.info.run_id)


def present_run(c, source_id: str) -> str | None:
    """The store's run for an exported id (``c``: an MLflow client): the run itself, or one imported from it."""
    run = run_or_none(c, source_id)
    if run is not None:
        return run.info.run_id
    ids = [e.experiment_id for e in c.search_experiments()]
    found = c.search_runs(ids, filter_string=f"tags.`{SOURCE_RUN_ID}` = '{source_id}'", max_results=1) if ids else []
    return found[0].info.run_id if found else None


def artifact_checkpoints(run_id: str) -> list[str]:
    """The run's checkpoints among its MLflow artifacts (``checkpoints/model_<it>.pt``), by iteration."""
    names = [a.path for a in tracking.client().list_artifacts(run_id, "checkpoints") if a.path.endswith(".pt")]
    return sorted(names, key=lambda n: int(os.path.basename(n)[6:-3]))
