"""A teacher's adaptation, made once and stored as its own MLflow run, reused by every `lab distill` that needs it.

`lab distill`'s adaptation (``adapt_teacher``: the teacher's own PPO under a privileged COM ramped in after each
spawn) depends on the teacher and on ``adaptation_key`` alone: the DaggerConfig fields of ``KEY_FIELDS``, the
distillation seed and torch's thread count (which orders the float sums). It leaves two things the DAgger after
it uses: the adapted actor and the state of torch's global generator, from which the student's initial weights and
DAgger's draws come. Both are stored (a run of kind "adaptation" in the teacher's experiment, a child of the
teacher, tagged with the key's hash; artifact ``ADAPTED_TEACHER``), so a later distillation of the same key loads
them and goes on bit for bit as if it had adapted itself (tests/test_stored_adaptation.py). The adaptation is a property of
the teacher, not of the student: `lab adapt` makes it right after a teacher's training (``make baseline``), and
every student of that teacher then pays DAgger alone. A change of ``adapt_teacher``'s math bumps
``ADAPTATION_FORMAT``, part of the key, so that an adaptation stored before it is not reused.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time

import torch

from lab.store import tracking
from lab.store.run_record import (ADAPTATION_KEY_TAG, ADAPTATION_KIND, ADAPTATION_SECONDS, ADAPTED_TEACHER, CONFIG_TAG,
                                  GIT_SHA_TAG, KIND_TAG, PROFILE_TAG, SEED_TAG, TEACHER_TAG, git_sha)
from trainers.errors import UserInputError
from trainers.ppo.runner import load_weights

ADAPTATION_FORMAT = "idh-adaptation/1"
KEY_FIELDS = ("com_reveal_s", "adapt_iterations", "adapt_critic_iterations", "adapt_envs", "adapt_critic")


def adaptation_key(cfg, seed: int) -> dict:
    """What an adaptation of a given teacher is a function of (module doc); ``cfg`` a DaggerConfig. The thread
    count is torch's now: call it where the adaptation runs."""
    return {"format": ADAPTATION_FORMAT, **{name: getattr(cfg, name) for name in KEY_FIELDS}, "seed": int(seed),
            "torch_threads": torch.get_num_threads()}


def key_hash(key: dict) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def find_adaptation(teacher_run: str, key: dict) -> str | None:
    """The newest finished adaptation run of ``teacher_run`` with ``key``, else None."""
    c = tracking.client()
    teacher = tracking.get_run(teacher_run)
    found = c.search_runs([teacher.info.experiment_id],
                          f"tags.`{KIND_TAG}` = '{ADAPTATION_KIND}' and tags.`{TEACHER_TAG}` = '{teacher_run}' and "
                          f"tags.`{ADAPTATION_KEY_TAG}` = '{key_hash(key)}' and attributes.status = 'FINISHED'",
                          order_by=["attributes.start_time DESC"], max_results=1)
    return found[0].info.run_id if found else None


def record_adaptation(teacher_run: str, key: dict, adapted: dict, rng_state: torch.Tensor, started: float) -> str:
    """Store an adaptation of ``teacher_run`` made since ``started`` (time.time(); ``adapted``: ``adapt_teacher``'s
    policy dict; ``rng_state``: torch's generator after it) as a finished run of its own, started then; return its
    id. Params adapt.<key field>; metric distill/adaptation_seconds, the adaptation's wall time."""
    seconds = time.time() - started
    c = tracking.client()
    teacher = tracking.get_run(teacher_run)
    tags = teacher.data.tags
    run_id = c.create_run(teacher.info.experiment_id, run_name=f"adaptation-{teacher.info.run_name}",
                          start_time=int(started * 1000), tags={
        KIND_TAG: ADAPTATION_KIND, TEACHER_TAG: teacher_run, "mlflow.parentRunId": teacher_run,
        ADAPTATION_KEY_TAG: key_hash(key), GIT_SHA_TAG: git_sha(),
        **{k: tags[k] for k in (CONFIG_TAG, SEED_TAG, PROFILE_TAG) if k in tags}}).info.run_id
    try:
        for name, value in key.items():
            c.log_param(run_id, f"adapt.{name}", value)
        c.log_metric(run_id, ADAPTATION_SECONDS, seconds)
        with tempfile.TemporaryDirectory(prefix="idh-adaptation-") as folder:
            path = os.path.join(folder, os.path.basename(ADAPTED_TEACHER))
            torch.save({**adapted, "adaptation_format": ADAPTATION_FORMAT, "rng_state": rng_state}, path)
            c.log_artifact(run_id, path, os.path.dirname(ADAPTED_TEACHER))
    except BaseException:
        c.set_terminated(run_id, "KILLED")
        raise
    c.set_terminated(run_id, "FINISHED")
    return run_id


def load_adaptation(run_id: str) -> tuple[dict, torch.Tensor]:
    """(the adapted policy dict as ``adapt_teacher`` returned it, torch's generator state after it) of a stored
    adaptation run; one line for a run that is none (weights_only: the file is data)."""
    c = tracking.client()
    if tracking.get_run(run_id).data.tags.get(KIND_TAG) != ADAPTATION_KIND:
        raise UserInputError(f"run {run_id} is not an adaptation run (`lab adapt --teacher RUN` makes one)")
    with tempfile.TemporaryDirectory(prefix="idh-adaptation-") as folder:
        try:
            path = c.download_artifacts(run_id, ADAPTED_TEACHER, folder)
        except Exception:  # noqa: BLE001 - mlflow's errors for a missing artifact vary by store
            raise UserInputError(f"adaptation run {run_id} has no {ADAPTED_TEACHER}; make it again with `lab adapt "
                                 "--teacher RUN`") from None
        saved = load_weights(path, "adaptation", "`lab adapt`")
    if (not isinstance(saved, dict) or saved.get("adaptation_format") != ADAPTATION_FORMAT
            or not isinstance(saved.get("rng_state"), torch.Tensor)):
        raise UserInputError(f"run {run_id}'s {ADAPTED_TEACHER} is not a {ADAPTATION_FORMAT} adaptation; "
                             "make it again with `lab adapt --teacher RUN`")
    rng_state = saved.pop("rng_state")
    saved.pop("adaptation_format")
    return saved, rng_state
