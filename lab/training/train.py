"""`lab train`: one teacher training as one MLflow run, resumable, with its checkpoint selected and walk-checked.

Every run records: tags idh.config, idh.seed, idh.profile, idh.git_sha, idh.config_hash, idh.local_dir,
idh.selected_checkpoint (lab/training/checkpoint_selection.py) and idh.walks (its end-of-run walk-check);
params = the flattened resolved config; artifacts = config/resolved.json, config/versions.json (package
versions), actuator/<net>.pt (the actuator net used), checkpoints/model_<it>.pt (atomic, every
run.save_interval iterations and at the end). Metrics: trainers.names (one step per iteration).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import random
import sys
import time
from pathlib import Path

import numpy as np
import torch

from lab.training import checkpoint_selection as selection
from lab.training.heartbeat import Heartbeat, console_heartbeat
from lab.training.stop_signal import sigterm_raises
from lab.store import tracking
from lab.config.io import config_hash, flatten, to_json
from lab.config.rsl import to_rsl_rl
from lab.config.schema import TrainConfig
from lab.store.paths import runs_dir
from lab.store.run_record import (
    CONFIG_HASH_TAG, CONFIG_TAG, FAILURE_TAG, GIT_SHA_TAG, KIND_TAG, LOCAL_DIR_TAG, PROFILE_TAG,
    SEED_TAG, STOPPED_AT_TRACKING_TAG, artifact_checkpoints, git_sha, load_run_config, package_versions,
)
from trainers.actuator.net import default_net_path
from trainers.env.curriculum import last_ramp_iteration
from trainers.env.go2_env import GO2Env
from trainers.eval.tracking import tracking_fraction
from trainers.errors import UserInputError, first_line
from trainers.names import (
    ASSIST_KP,
    CLIPPED_FRACTION,
    COMMAND_SCALE,
    DR_SCALE,
    DYNAMICS_REWARD_SHARE,
    ENV_STEPS_PER_S,
    EPISODE_LENGTH,
    MEAN_REWARD,
    NOISE_STD_CAP,
    PENALTY_SCALE,
    episode_sum_key,
)
from trainers.ppo.runner import IDHRunner, checkpoints, read_checkpoint

def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _start_run(cfg: TrainConfig, extra_tags: dict[str, str] | None = None) -> tuple[str, str]:
    """Create the MLflow run with its tags and working folder; return (run_id, local dir)."""
    c = tracking.client()
    exp = tracking.experiment_id(cfg.run.experiment)
    tags = {CONFIG_TAG: cfg.run.config, SEED_TAG: str(cfg.run.seed), PROFILE_TAG: cfg.run.profile,
            GIT_SHA_TAG: git_sha(), CONFIG_HASH_TAG: config_hash(cfg), KIND_TAG: "teacher",
            **(extra_tags or {})}
    run = c.create_run(exp, run_name=f"{cfg.run.config}-s{cfg.run.seed}", tags=tags)
    run_id = run.info.run_id
    local = runs_dir() / run_id
    local.mkdir(parents=True, exist_ok=True)
    c.set_tag(run_id, LOCAL_DIR_TAG, str(local))
    return run_id, str(local)


def _record_run(c, cfg: TrainConfig, run_id: str, local: str) -> None:
    """Params, resolved config, package versions and the actuator net of a new run."""
    local = Path(local)
    params = flatten(cfg)
    from mlflow.entities import Param

    items = [Param(k, v[:6000]) for k, v in params.items()]
    for i in range(0, len(items), 100):
        c.log_batch(run_id, params=items[i:i + 100])
    (local / "resolved.json").write_text(to_json(cfg))
    (local / "versions.json").write_text(json.dumps(package_versions(), indent=2))
    c.log_artifact(run_id, str(local / "resolved.json"), "config")
    c.log_artifact(run_id, str(local / "versions.json"), "config")
    c.log_artifact(run_id, cfg.env.robot.actuator_net or default_net_path(), "actuator")


def _last_logged_step(run_id: str) -> int:
    hist = tracking.client().get_metric_history(run_id, ENV_STEPS_PER_S)  # logged every iteration
    return max((m.step for m in hist), default=-1)


def _tracking_of(metrics: dict[str, float], env) -> float | None:
    """An iteration's tracking fraction from its buffered metrics, at the env's resolved weight of the term
    (None when no episode ended in it)."""
    return tracking_fraction(metrics.get(episode_sum_key("tracking_lin_vel")), metrics.get(EPISODE_LENGTH),
                             env.weights["tracking_lin_vel"])


class _CompactConsole:
    """A progress line per iteration the heartbeat has due (``runner.on_iteration``; every one on the console)
    instead of rsl-rl's 40-line report: iteration, ETA, env steps/s, rewards, curricula, the update's share."""

    def __init__(self, runner: IDHRunner, total: int, heartbeat: Heartbeat):
        self.runner, self.total, self.heartbeat = runner, total, heartbeat  # the console: console_heartbeat()
        self._t0 = time.time()
        self._first: int | None = None
        runner.on_iteration.append(self)

    def __call__(self, it: int, timing: dict) -> None:
        self._first = it if self._first is None else self._first
        if not self.heartbeat.due(it, self.total):
            return
        done = it - self._first + 1
        eta = (time.time() - self._t0) / done * (self.total - 1 - it)
        m = self.runner.logger.writer.pending
        fps = m.get(ENV_STEPS_PER_S, 0.0)
        track, length = _tracking_of(m, self.runner.env), m.get(EPISODE_LENGTH, 0.0)
        reward = m.get(MEAN_REWARD)
        parts = [f"it {it + 1:>5}/{self.total}", f"ETA {int(eta) // 60:d}:{int(eta) % 60:02d}", f"{fps:,.0f} steps/s"]
        if reward is not None:
            parts.append(f"reward {reward:8.3f}")
        if track is not None:  # share of the term's maximum, as `lab bench learn` counts it
            parts.append(f"tracking {track:5.3f}  episode {length:4.1f} s")
        if CLIPPED_FRACTION in m:
            parts.append(f"clipped {m[CLIPPED_FRACTION]:.2f}")
        if DYNAMICS_REWARD_SHARE in m:
            parts.append(f"dyn share {m[DYNAMICS_REWARD_SHARE]:.2f}")
        curricula = [f"{label} {m[key]:.2f}" for key, label, end in
                     ((ASSIST_KP, "assist kp", 0.0), (DR_SCALE, "dr", 1.0), (PENALTY_SCALE, "pen", 1.0),
                      (COMMAND_SCALE, "cmd", 1.0), (NOISE_STD_CAP, "std cap", None))
                     if key in m and m[key] != end]
        parts += curricula
        learn = timing["learn_time"] / max(timing["collect_time"] + timing["learn_time"], 1e-9)
        parts.append(f"update {100 * learn:.0f}%")
        self.heartbeat.say("  ".join(parts))


class TrackingReached(Exception):
    """Raised after the iteration whose tracking fraction first reached ``run.stop_at_tracking``."""

    def __init__(self, iteration: int, fraction: float):
        super().__init__(f"tracking fraction {fraction:.3f} at iteration {iteration + 1}")
        self.iteration, self.fraction = iteration, fraction


def _stop_at_tracking(runner: IDHRunner, threshold: float) -> None:
    """After each iteration (``runner.on_iteration``) end training once the iteration's tracking fraction
    (``trainers.eval.tracking.tracking_fraction``) is >= threshold, counting only iterations at the curricula's end
    (no assistance, full ranges, weights and commands: a warm-started fraction is not a result)."""
    env = runner.env
    settled_from = last_ramp_iteration(env.cfg.curriculum)

    def check(it: int, timing: dict) -> None:
        fraction = _tracking_of(runner.logger.writer.pending, env)  # this iteration's, flushed by the next save
        settled = it >= settled_from and env.commands.scale >= 1.0
        if settled and fraction is not None and fraction >= threshold:
            raise TrackingReached(it, fraction)

    runner.on_iteration.append(check)


def readable_checkpoint(folder: str, console: bool = True, run_id: str | None = None) -> str | None:
    """The newest checkpoint in ``folder`` that reads back, else (with ``run_id``) the newest intact copy among
    the run's MLflow artifacts, put back into ``folder``; None when there is none. Torn files are named in one
    line."""
    found = checkpoints(folder)
    torn = []
    chosen = None
    for path in reversed(found):
        try:
            read_checkpoint(path)
        except UserInputError:
            torn.append(os.path.basename(path))
            continue
        chosen = path
        break
    local = chosen is not None
    if not local and run_id is not None:
        chosen = _checkpoint_from_artifacts(run_id, folder)
    if console and torn:
        shown = ", ".join(torn[:3]) + (f" and {len(torn) - 3} more" if len(torn) > 3 else "")
        where = (f"; resuming from {'the previous good checkpoint' if local else 'the artifact copy'} "
                 f"{os.path.basename(chosen)}" if chosen else "")
        print(f"skipping {len(torn)} checkpoint(s) that cannot be read ({shown}){where}", flush=True)
    return chosen


def _checkpoint_from_artifacts(run_id: str, folder: str) -> str | None:
    """The newest checkpoint of the run's MLflow artifacts that reads back, copied over the torn file in
    ``folder``; None when none does."""
    import shutil
    import tempfile

    c = tracking.client()
    for name in reversed(artifact_checkpoints(run_id)):
        with tempfile.TemporaryDirectory(prefix="idh-ckpt-") as tmp:
            path = c.download_artifacts(run_id, name, tmp)
            try:
                read_checkpoint(path)
            except UserInputError:
                continue
            target = os.path.join(folder, os.path.basename(name))
            shutil.copyfile(path, target + ".part")
            os.replace(target + ".part", target)
            return target
    return None


def train(cfg: TrainConfig | None = None, resume: str | None = None, console: bool = True,
          tags: dict[str, str] | None = None, heartbeat: Heartbeat | None = None) -> str:
    """Train (or resume) one run; return its MLflow run id. Raises TrainingDivergedError on NaN/inf.
    ``heartbeat``: with ``console=False``, its progress lines (a sweep's trainings).

    Once the MLflow run exists, every way out but success ends it: FINISHED, FAILED (an error; its first
    line in the tag ``idh.failure``) or KILLED (SIGTERM, Ctrl-C)."""
    if not resume:
        cfg.env.check_files()  # before the store is opened: a bad file leaves nothing behind
    c = tracking.client()
    if resume:
        cfg, local = load_run_config(resume)
        if tracking.get_run(resume).info.status == "FINISHED":
            if console:
                print(f"run {resume} is FINISHED; nothing to resume", flush=True)
            return resume
        run_id, skip = resume, _last_logged_step(resume)
        checkpoint = readable_checkpoint(local, console, resume)
        if checkpoint is None:
            raise UserInputError(f"run {resume!r} has no readable checkpoint in {local}; start it again instead")
        c.update_run(run_id, status="RUNNING")
    else:
        assert cfg is not None
        run_id, local = _start_run(cfg, tags)
        skip, checkpoint = -1, None
    try:
        with sigterm_raises():
            if not resume:
                _record_run(c, cfg, run_id, local)
            _train_run(c, cfg, run_id, local, skip, checkpoint, console, heartbeat)
    except Exception as exc:
        c.set_tag(run_id, FAILURE_TAG, first_line(exc, 500))
        c.set_terminated(run_id, "FAILED")
        raise
    except BaseException:
        c.set_terminated(run_id, "KILLED")
        raise
    c.set_terminated(run_id, "FINISHED")
    return run_id


def _train_run(c, cfg: TrainConfig, run_id: str, local: str, skip: int, checkpoint: str | None,
               console: bool, heartbeat: Heartbeat | None = None) -> None:
    """The training of ``train`` inside its MLflow run: env, runner, iterations, the selected checkpoint
    (``run.select_checkpoint``) and its end-of-run walk-check (lab/training/checkpoint_selection.py)."""
    resume = checkpoint is not None
    _seed_everything(cfg.run.seed + (skip + 1 if resume else 0))
    torch.set_num_threads(cfg.run.collect_threads)
    env = GO2Env(cfg.env)
    writer = {"class_name": "lab.store.log_writer:MlflowLogWriter", "run_id": run_id, "skip_through": skip}
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints its model summaries
        runner = IDHRunner(env, to_rsl_rl(cfg, logger=writer), log_dir=local, device=cfg.run.device)
    start = runner.resume_from(checkpoint) if checkpoint else 0
    remaining = cfg.run.iterations - start
    beat = console_heartbeat() if console else heartbeat
    if beat is not None:
        _CompactConsole(runner, cfg.run.iterations, beat)
        beat.say(f"run {run_id} ({cfg.run.config}, seed {cfg.run.seed}, profile {cfg.run.profile}): "
                 f"{'resuming at iteration ' + str(start + 1) if resume else 'starting'}, {cfg.env.num_envs} envs, "
                 f"store {tracking.redact(tracking.tracking_uri())}")
    if cfg.run.stop_at_tracking > 0:
        _stop_at_tracking(runner, cfg.run.stop_at_tracking)
    if cfg.run.select_checkpoint == "validation":
        runner.on_checkpoint = selection.validation_hook(cfg, runner, run_id, console)
    last_iteration = cfg.run.iterations - 1
    with contextlib.redirect_stdout(sys.stdout if console else io.StringIO()):
        try:
            if resume and runner.on_checkpoint is not None:  # killed between its save and its validation
                runner.on_checkpoint(start - 1, checkpoint)
            if remaining > 0:
                runner.learn(remaining, init_at_random_ep_len=not resume)
        except TrackingReached as reached:
            last_iteration = reached.iteration
            runner.on_checkpoint = None  # stopped by tracking: this checkpoint is the run's end, not a candidate
            runner.save(os.path.join(local, selection.checkpoint_file(last_iteration)))
            c.set_tag(run_id, STOPPED_AT_TRACKING_TAG, str(last_iteration + 1))
            if console:
                print(f"stopping: {reached} >= run.stop_at_tracking {cfg.run.stop_at_tracking}", flush=True)
        except selection.CheckpointSelected as chosen:
            last_iteration = chosen.iteration
            if console:
                print(f"stopping: {chosen}", flush=True)
    runner.on_checkpoint = None
    iteration, reason = selection.choose(cfg, run_id, last_iteration)
    selection.record_selection(run_id, iteration, reason, console)
    if cfg.run.gait_eval_steps > 0:
        selection.end_of_run_check(cfg, runner, run_id, local, iteration, console)
