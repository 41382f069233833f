"""A stand-in training: an MLflow run with the metrics a study's objective reads and no env step.

A study file with ``[trainer] kind = "stand_in"`` runs its scheduling, storage, leases, retries and pruning
for real while each seed costs ``seconds`` of sleep instead of a training: a study and its storage are checked in
seconds before they train for hours, and the sweep's fault tests put the scheduler, not PPO, under test.

What a stand-in seed logs, for steps 0 .. STEPS - 1 (the objective averages the last ``last_k`` of them):
    tracking_lin_vel episode sum = 1
    each of the n efficiency terms  = -(d / n) - 0.001 * seed
    d = |log10(max(alpha_dyn, 1e-6) / alpha*)| + |log10(max(|w_dyn|, 1e-6) / |w*|)|
with (alpha*, w*) with_aux's (3e-4, -1e-2): the score, efficiency summed over the terms, is -d - 0.001 n seed,
highest at with_aux's point, so a search on stand-ins shows which way its sampler moves.
Its runs live in the experiment ``idh-PROFILE-stand-in`` with ``idh.kind = stand_in``: never reused, evaluated
or reported as trainings.
"""

from __future__ import annotations

import math
import time

from lab.config.io import config_hash
from lab.config.presets import CONFIGURATIONS
from lab.config.schema import TrainConfig
from lab.store import tracking
from lab.store.run_record import CONFIG_HASH_TAG, CONFIG_TAG, KIND_TAG, PROFILE_TAG, SEED_TAG
from trainers.names import episode_sum_key

STEPS = 10
STAND_IN_SECONDS = 1.0  # a seed's wall time when the study file gives no trainer.seconds
STAND_IN_KIND = "stand_in"
FLOOR = 1e-6  # alpha_dyn = 0 (no dynamics loss) counts as 1e-6: 2.5 decades below alpha*


def distance_decades(alpha_dyn: float, w_dyn: float) -> float:
    """d: decades of |alpha_dyn| and |w_dyn| from with_aux's coefficients, summed."""
    star = CONFIGURATIONS["with_aux"]
    return (abs(math.log10(max(alpha_dyn, FLOOR) / star["alpha_dyn"]))
            + abs(math.log10(max(abs(w_dyn), FLOOR) / abs(star["w_dyn"]))))


def stand_in_metrics(cfg: TrainConfig, efficiency_terms: list[str]) -> dict[str, float]:
    """The episode sums a stand-in seed logs at every step (the formula in the module docstring)."""
    d = distance_decades(cfg.idh.alpha_dyn, cfg.idh.w_dyn)
    n = len(efficiency_terms)
    return {episode_sum_key("tracking_lin_vel"): 1.0,
            **{episode_sum_key(t): -d / n - 0.001 * cfg.run.seed for t in efficiency_terms}}


def stand_in_train(cfg: TrainConfig, experiment: str, tags: dict[str, str], seconds: float,
                   efficiency_terms: list[str]) -> str:
    """Create a stand-in run of ``cfg`` in ``experiment``, log its metrics over ``seconds`` (STEPS steps), end it
    FINISHED; return its run id. Killed midway, it stays RUNNING like a killed training."""
    c = tracking.client()
    run = c.create_run(tracking.experiment_id(experiment), run_name=f"{cfg.run.config}-s{cfg.run.seed}-stand-in",
                       tags={CONFIG_TAG: cfg.run.config, SEED_TAG: str(cfg.run.seed), PROFILE_TAG: cfg.run.profile,
                             CONFIG_HASH_TAG: config_hash(cfg), KIND_TAG: STAND_IN_KIND, **tags})
    run_id = run.info.run_id
    from mlflow.entities import Metric

    metrics = stand_in_metrics(cfg, efficiency_terms)
    for step in range(STEPS):
        time.sleep(seconds / STEPS)
        now = int(time.time() * 1000)
        c.log_batch(run_id, metrics=[Metric(key, value, now, step) for key, value in metrics.items()])
    c.set_terminated(run_id, "FINISHED")
    return run_id
