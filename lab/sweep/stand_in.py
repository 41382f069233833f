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
from lab.store.run_record import CONFIG_HASH_TAG, CONFIG_TAG, KIND_TAG, PROFILE_TAG, SEED_TAG, WALKS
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
                   efficiency_terms: list[str], walks: bool | None = None) -> str:
    """Create a stand-in run of ``cfg`` in ``experiment``, log its metrics over ``seconds`` (STEPS steps), end it
    FINISHED; return its run id. Killed midway, it stays RUNNING like a killed training. ``walks``: its verdict
    tag (a map's constraint), none when None."""
    c = tracking.client()
    verdict = {} if walks is None else {WALKS: "yes" if walks else "no"}
    run = c.create_run(tracking.experiment_id(experiment), run_name=f"{cfg.run.config}-s{cfg.run.seed}-stand-in",
                       tags={CONFIG_TAG: cfg.run.config, SEED_TAG: str(cfg.run.seed), PROFILE_TAG: cfg.run.profile,
                             CONFIG_HASH_TAG: config_hash(cfg), KIND_TAG: STAND_IN_KIND, **verdict, **tags})
    run_id = run.info.run_id
    from mlflow.entities import Metric

    metrics = stand_in_metrics(cfg, efficiency_terms)
    for step in range(STEPS):
        time.sleep(seconds / STEPS)
        now = int(time.time() * 1000)
        c.log_batch(run_id, metrics=[Metric(key, value, now, step) for key, value in metrics.items()])
    c.set_terminated(run_id, "FINISHED")
    return run_id


LOG_STEPS, LOG_RATE_HZ = 200, 50.0  # a stand-in robot log: 4 s of the protocol's first command
STAND_IN_FALLS_FROM = 0.05  # a map's stand-in teacher does not walk from this |w_dyn| on (its constraint under test)


def stand_in_log(alpha_dyn: float, w_dyn: float, seed: int, run_id: str):
    """A map's stand-in robot log (no env step): every joint's torque tau_j(t) = A sin(2 pi 2 t + j), with
    A = 10 (1 + d) N m, d = ``distance_decades`` + 0.01 seed, so its Table IV effort rows grow with the distance
    from with_aux's coefficients; the base tracks its 0.6 m/s command exactly; q = q_des = 0, dq = 0.1."""
    import numpy as np
    import pandas as pd

    from reports import robot_log as RL

    t = np.arange(LOG_STEPS) / LOG_RATE_HZ
    amplitude = 10.0 * (1.0 + distance_decades(alpha_dyn, w_dyn) + 0.01 * seed)
    data = {"time": t}
    phases = {f: np.zeros((LOG_STEPS, 12)) for f in RL.JOINT_FIELDS}
    phases["tau"] = amplitude * np.sin(2 * np.pi * 2.0 * t[:, None] + np.arange(12)[None, :])
    phases["dq"] = np.full((LOG_STEPS, 12), 0.1)
    for f in RL.JOINT_FIELDS:
        for j, col in enumerate(RL.joint_columns(f)):
            data[col] = phases[f][:, j]
    for c, v in zip(RL.COMMAND_COLUMNS, (0.6, 0.0, 0.0)):
        data[c] = np.full(LOG_STEPS, v)
    for c, v in zip(RL.BASE_VELOCITY_COLUMNS, (0.6, 0.0, 0.0)):
        data[c] = np.full(LOG_STEPS, v)
    meta = RL.LogMeta(configuration="stand_in", run_id=run_id, source="sim", rate_hz=LOG_RATE_HZ, policy="teacher")
    return RL.RobotLog(meta, pd.DataFrame(data))
