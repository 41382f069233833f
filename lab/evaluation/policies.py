"""Load a trained run's policy with an env built from its recorded config (for eval, replay, export)."""

from __future__ import annotations

import contextlib
import io
import os

import numpy as np

from lab.store import tracking
from lab.store.paths import data_dir
from lab.config.overrides import apply_override
from lab.config.rsl import to_rsl_rl
from lab.store.run_record import artifact_checkpoints, load_run_config, selected_checkpoint_name
from trainers.env.go2_env import GO2Env, base_frame, quat_to_rotmat
from trainers.host import to_host
from trainers.errors import UserInputError
from trainers.ppo.runner import ACTOR_ONLY, IDHRunner, latest_checkpoint


def checkpoint_path(run_id: str, local_dir: str) -> str:
    """The run's policy checkpoint: its selected one (``idh.selected_checkpoint``, lab/training/checkpoint_selection.py),
    or the latest while it has none; from its working folder, else downloaded from its MLflow artifacts."""
    selected = selected_checkpoint_name(run_id)
    if selected and os.path.isfile(os.path.join(local_dir, selected)):
        return os.path.join(local_dir, selected)
    path = None if selected else latest_checkpoint(local_dir)
    if path:
        return path
    names = artifact_checkpoints(run_id)
    if selected:
        names = [n for n in names if os.path.basename(n) == selected]
    if not names:
        if selected:
            raise UserInputError(f"run {run_id!r}: its selected checkpoint {selected} is neither in {local_dir} "
                                 f"nor among its artifacts")
        raise UserInputError(f"run {run_id!r} has no checkpoint yet; let `lab train` save one (run.save_interval)")
    cache = data_dir() / "cache" / "artifacts" / run_id  # kept: the next load of this run reads it from here
    cache.mkdir(parents=True, exist_ok=True)
    return tracking.client().download_artifacts(run_id, names[-1], str(cache))


def load_policy(run_id: str, num_envs: int = 1, overrides: tuple[str, ...] = (), checkpoint: str | None = None,
                actor_only: bool = False):
    """(env, deterministic policy, config, runner) of a run at its latest checkpoint (or ``checkpoint``, a
    model_<it>.pt path); ``overrides`` apply to its config (e.g. commands). The env runs the curricula's end
    state: the actuator model alone, the full randomization ranges. ``actor_only``: the checkpoint's actor and
    iteration alone, the critic and optimizer as the runner made them (a committed run holds no others)."""
    cfg, local = load_run_config(run_id)
    cfg.env.num_envs = num_envs
    for o in overrides:
        apply_override(cfg, o)
    env = GO2Env(cfg.env)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = IDHRunner(env, to_rsl_rl(cfg), log_dir=None)
        runner.load(checkpoint or checkpoint_path(run_id, local), ACTOR_ONLY if actor_only else None)
    return env, runner.get_inference_policy(), cfg, runner


def robot_state(env: GO2Env, obs) -> dict[str, np.ndarray]:
    """What eval and replay record of every robot after a step, (num_envs, ...) each: joint q and dq,
    position targets q_des, the applied torque tau (mean over the step's substeps), the command
    (vx, vy, wz) and the base velocity in the base frame (R^T v). Some are views of the env's live
    arrays: copy them out before the next step (both callers store them into their own arrays)."""
    return {"q": to_host(env.qpos)[:, env.index.joint_qpos], "dq": to_host(env.qvel)[:, env.index.joint_dof],
            "q_des": to_host(env.q_des), "tau": to_host(obs["tau_applied"]), "cmd": to_host(env.commands.commands),
            "base_vel": to_host(base_frame(quat_to_rotmat(env.qpos[:, 3:7]), env.qvel[:, :3]))}
