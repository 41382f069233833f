"""Which checkpoint is a training run's policy (``run.select_checkpoint``), and the run's end-of-run walk-check.

- "last": the run's last checkpoint.
- "validation": from the iteration the curricula end at (``last_ramp_iteration``: no assistance, full ranges
  and weights), every ``run.validation_every``-th iteration's checkpoint and the run's last are walk-checked
  (``lab.evaluation.walk_check.check_policy``, the verdict's criteria) at ``run.validation_seed``, never near the
  evaluation seeds that judge the teacher, with ``run.validation_robots`` protocol robots at once (each judged
  as the verdict's one robot; one protocol and one gait rollout instead of one per seed: a third of the cost
  of three seeds). Its score is the number of protocol robots that track plus one each for trotting and for
  few falls; it walks at the full score. The first checkpoint that walks is the run's policy and training
  stops after it (``CheckpointSelected``); when none does, the best-scoring one (the latest of a tie), and the
  reason says so. Each validated checkpoint logs ``validation/score`` at its iteration, so a resumed run knows
  what was validated before.
The choice is tagged on the run (``lab.store.run_record``: ``idh.selected_checkpoint``, ``selected_iteration``,
``selected_by``), which ``lab eval``, ``lab distill``, ``lab export``, ``lab walk-check`` and reports read.
Then the end-of-run walk-check of the selected checkpoint at ``EVALUATION_SEEDS`` (``run.gait_eval_steps`` > 0)
logs ``walk/seeds_walked`` and the gait of the first seed (``gait/*``) and tags ``idh.walks``: a run's own log
says whether it walks, under the verdict's conditions, with the gait on its training commands beside it.
"""

from __future__ import annotations

import os
import time

import torch

from lab.store import tracking
from lab.config.schema import EVALUATION_SEEDS, TrainConfig
from lab.store.run_record import SELECTED_BY, SELECTED_CHECKPOINT, SELECTED_ITERATION, WALK_SEEDS_WALKED, WALKS
from lab.evaluation.walk_check import check_policy, describe, speed_metrics
from trainers.env.curriculum import last_ramp_iteration
from trainers.names import GAIT_PREFIX

VALIDATION_SCORE = "validation/score"  # at a validated checkpoint's iteration (module doc)


class CheckpointSelected(Exception):
    """Raised by the validation hook after the first checkpoint that walks on the validation robots."""

    def __init__(self, iteration: int):
        super().__init__(f"iteration {iteration + 1} walks at the validation seed")
        self.iteration = iteration


def checkpoint_file(iteration: int) -> str:
    """rsl-rl's checkpoint name for a (0-based) iteration."""
    return f"model_{iteration}.pt"


def _check_rows(cfg: TrainConfig, policy, seeds, training_gait_seed: int | None = None,
                protocol_robots: int = 1) -> list[dict]:
    """``check_policy`` at each seed, leaving torch's global RNG as it found it: building an env draws from it
    (the actuator net's layers initialise before their weights load), and a validated run must train exactly
    as an unvalidated one."""
    r = cfg.run
    with torch.random.fork_rng(devices=[]):
        return [{"seed": s, **check_policy(cfg, lambda _env: policy, s, r.protocol_eval_steps, r.gait_eval_envs,
                                           r.gait_eval_steps, training_gait=s == training_gait_seed,
                                           protocol_robots=protocol_robots)} for s in seeds]


def full_score(cfg: TrainConfig) -> int:
    """The validation score of a checkpoint that walks: every protocol robot tracks, it trots, few falls."""
    return cfg.run.validation_robots + 2


def score(row: dict) -> int:
    return int(row["robots_tracking"]) + int(row["trots"]) + int(row["few_falls"])


def _line(kind: str, iteration: int, row: dict) -> str:
    return f"{kind}: " + describe({"iteration": iteration + 1, **row})


def validated(run_id: str) -> dict[int, int]:
    """{iteration: validation score} of a run's validated checkpoints so far."""
    return {m.step: int(m.value) for m in tracking.client().get_metric_history(run_id, VALIDATION_SCORE)}


def validation_hook(cfg: TrainConfig, runner, run_id: str, console: bool):
    """``runner.on_checkpoint`` for "validation": walk-check a due checkpoint (module doc) with the runner's
    current policy, log its score, raise ``CheckpointSelected`` when it walks."""
    settled_from = last_ramp_iteration(cfg.env.curriculum)
    full = full_score(cfg)

    def on_checkpoint(iteration: int, path: str) -> None:
        done = validated(run_id)
        walked = [it for it, n in done.items() if n == full]
        if walked:  # selected before a kill: a resumed run stops at once
            raise CheckpointSelected(min(walked))
        due = iteration % cfg.run.validation_every == 0 or iteration == cfg.run.iterations - 1
        if iteration < settled_from or not due or iteration in done:
            return
        (row,) = _check_rows(cfg, runner.get_inference_policy(), (cfg.run.validation_seed,),
                             protocol_robots=cfg.run.validation_robots)
        runner.alg.train_mode()
        tracking.client().log_metric(run_id, VALIDATION_SCORE, score(row), step=iteration)
        if console:
            print(_line("validation", iteration, row) + f"  score {score(row)}/{full}", flush=True)
        if row["walks"]:
            raise CheckpointSelected(iteration)

    return on_checkpoint


def choose(cfg: TrainConfig, run_id: str, last_iteration: int) -> tuple[int, str]:
    """(iteration, reason) of the run's policy once training ended at ``last_iteration`` (module doc)."""
    if cfg.run.select_checkpoint == "last":
        return last_iteration, "last"
    where = f"seed {cfg.run.validation_seed}, {cfg.run.validation_robots} protocol robots"
    done = validated(run_id)
    if not done:
        return last_iteration, (f"validation: no checkpoint at the full ranges was validated (from iteration "
                                f"{last_ramp_iteration(cfg.env.curriculum) + 1}); the last")
    best = max(done, key=lambda it: (done[it], it))
    if done[best] == full_score(cfg):
        return best, f"validation: the first checkpoint that walks at {where}"
    return best, f"validation: none walks at {where}; the latest of the best score ({done[best]} of {full_score(cfg)})"


def record_selection(run_id: str, iteration: int, reason: str, console: bool) -> None:
    c = tracking.client()
    for key, value in ((SELECTED_CHECKPOINT, checkpoint_file(iteration)), (SELECTED_ITERATION, str(iteration + 1)),
                       (SELECTED_BY, reason)):
        c.set_tag(run_id, key, value)
    if console:
        print(f"selected checkpoint: {checkpoint_file(iteration)} (iteration {iteration + 1}; {reason})", flush=True)


def end_of_run_check(cfg: TrainConfig, runner, run_id: str, local: str, iteration: int, console: bool) -> list[dict]:
    """The walk-check of the selected checkpoint (loaded into ``runner``) at ``EVALUATION_SEEDS`` (module doc)."""
    runner.load(os.path.join(local, checkpoint_file(iteration)))
    rows = _check_rows(cfg, runner.get_inference_policy(), EVALUATION_SEEDS, training_gait_seed=EVALUATION_SEEDS[0])
    walked = sum(r["walks"] for r in rows)
    c = tracking.client()
    gait = rows[0]["gait"]
    metrics = {GAIT_PREFIX + k: v for k, v in gait.items()}
    metrics[WALK_SEEDS_WALKED] = walked
    metrics.update({"walk/training_commands/" + k: v for k, v in rows[0]["training_gait"].items()
                    if k in ("falls_per_env_minute", "stance_slip_m_s", "trots")})
    now = int(time.time() * 1000)
    batch = [tracking.Metric(k, float(v), now, iteration) for k, v in metrics.items()]
    batch += [tracking.Metric(k, v, now, row["seed"]) for row in rows for k, v in speed_metrics(row).items()]
    c.log_batch(run_id, metrics=batch)
    c.set_tag(run_id, WALKS, "yes" if walked == len(rows) else "no")
    if console:
        for row in rows:
            print(_line("walk-check", iteration, row), flush=True)
        t = rows[0]["training_gait"]
        print(f"training commands (seed {EVALUATION_SEEDS[0]}, {cfg.run.gait_eval_envs} robots): slip "
              f"{t['stance_slip_m_s']:.2f} m/s, falls {t['falls_per_env_minute']:.2f}/min (information)", flush=True)
        print(f"walks at evaluation seeds {','.join(str(r['seed']) for r in rows if r['walks']) or 'none'} of "
              f"{','.join(str(s) for s in EVALUATION_SEEDS)}: {'walks' if walked == len(rows) else 'does not walk'}",
              flush=True)
    return rows
