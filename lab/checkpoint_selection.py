"""Which checkpoint is a training run's policy (``run.select_checkpoint``), and the run's end-of-run walk-check.

- "last": the run's last checkpoint.
- "validation": from the iteration the curricula end at (``last_ramp_iteration``: no assistance, full ranges
  and weights), every ``run.validation_every``-th iteration's checkpoint and the run's last are walk-checked
  (``lab.walk_check.check_policy``, the verdict's criteria) at ``run.validation_seeds``, never at the
  evaluation seeds that judge the teacher. The first checkpoint that walks at every validation seed is the
  run's policy and training stops after it (``CheckpointSelected``); when none does, the checkpoint that walks
  at the most validation seeds (the latest of a tie), and the reason says so. Each validated checkpoint logs
  ``validation/seeds_walked`` at its iteration, so a resumed run knows what was validated before.
The choice is tagged on the run (``lab.run_record``: ``idh.selected_checkpoint``, ``selected_iteration``,
``selected_by``), which ``lab eval``, ``lab distill``, ``lab export``, ``lab walk-check`` and reports read.
Then the end-of-run walk-check of the selected checkpoint at ``EVALUATION_SEEDS`` (``run.gait_eval_steps`` > 0)
logs ``walk/seeds_walked`` and the gait of the first seed (``gait/*``) and tags ``idh.walks``: a run's own log
says whether it walks, under the verdict's conditions, with the gait on its training commands beside it.
"""

from __future__ import annotations

import os
import time

import torch

from lab import tracking
from lab.config.schema import EVALUATION_SEEDS, TrainConfig
from lab.run_record import SELECTED_BY, SELECTED_CHECKPOINT, SELECTED_ITERATION, WALKS
from lab.walk_check import check_policy, describe
from trainers.env.curriculum import last_ramp_iteration
from trainers.names import GAIT_PREFIX

VALIDATION_SEEDS_WALKED = "validation/seeds_walked"  # at a validated checkpoint's iteration
WALK_SEEDS_WALKED = "walk/seeds_walked"  # the end-of-run check: evaluation seeds at which the policy walks


class CheckpointSelected(Exception):
    """Raised by the validation hook after the checkpoint that walks at every validation seed."""

    def __init__(self, iteration: int):
        super().__init__(f"iteration {iteration + 1} walks at every validation seed")
        self.iteration = iteration


def checkpoint_file(iteration: int) -> str:
    """rsl-rl's checkpoint name for a (0-based) iteration."""
    return f"model_{iteration}.pt"


def _check_rows(cfg: TrainConfig, policy, seeds, training_gait_seed: int | None = None) -> list[dict]:
    """``check_policy`` at each seed, leaving torch's global RNG as it found it: building an env draws from it
    (the actuator net's layers initialise before their weights load), and a validated run must train exactly
    as an unvalidated one."""
    r = cfg.run
    with torch.random.fork_rng(devices=[]):
        return [{"seed": s, **check_policy(cfg, lambda _env: policy, s, r.protocol_eval_steps, r.gait_eval_envs,
                                           r.gait_eval_steps, training_gait=s == training_gait_seed)} for s in seeds]


def _line(kind: str, iteration: int, row: dict) -> str:
    return f"{kind}: " + describe({"iteration": iteration + 1, **row})


def validated(run_id: str) -> dict[int, int]:
    """{iteration: validation seeds walked} of a run's validated checkpoints so far."""
    return {m.step: int(m.value) for m in tracking.client().get_metric_history(run_id, VALIDATION_SEEDS_WALKED)}


def validation_hook(cfg: TrainConfig, runner, run_id: str, console: bool):
    """``runner.on_checkpoint`` for "validation": walk-check a due checkpoint (module doc) at the validation
    seeds with the runner's current policy, log the count, raise ``CheckpointSelected`` when it walks at all."""
    settled_from = last_ramp_iteration(cfg.env.curriculum)
    seeds = tuple(cfg.run.validation_seeds)

    def on_checkpoint(iteration: int, path: str) -> None:
        done = validated(run_id)
        walked_all = [it for it, n in done.items() if n == len(seeds)]
        if walked_all:  # selected before a kill: a resumed run stops at once
            raise CheckpointSelected(min(walked_all))
        due = iteration % cfg.run.validation_every == 0 or iteration == cfg.run.iterations - 1
        if iteration < settled_from or not due or iteration in done:
            return
        rows = _check_rows(cfg, runner.get_inference_policy(), seeds)
        runner.alg.train_mode()
        walked = sum(r["walks"] for r in rows)
        tracking.client().log_metric(run_id, VALIDATION_SEEDS_WALKED, walked, step=iteration)
        if console:
            for row in rows:
                print(_line("validation", iteration, row), flush=True)
        if walked == len(seeds):
            raise CheckpointSelected(iteration)

    return on_checkpoint


def choose(cfg: TrainConfig, run_id: str, last_iteration: int) -> tuple[int, str]:
    """(iteration, reason) of the run's policy once training ended at ``last_iteration`` (module doc)."""
    if cfg.run.select_checkpoint == "last":
        return last_iteration, "last"
    seeds = ",".join(str(s) for s in cfg.run.validation_seeds)
    done = validated(run_id)
    if not done:
        return last_iteration, (f"validation: no checkpoint at the full ranges was validated (from iteration "
                                f"{last_ramp_iteration(cfg.env.curriculum) + 1}); the last")
    best = max(done, key=lambda it: (done[it], it))
    n = len(cfg.run.validation_seeds)
    if done[best] == n:
        return best, f"validation: the first checkpoint that walks at seeds {seeds}"
    return best, f"validation: none walks at every seed {seeds}; the latest of the most ({done[best]} of {n})"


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
    c.log_batch(run_id, metrics=[tracking.Metric(k, float(v), now, iteration) for k, v in metrics.items()])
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
