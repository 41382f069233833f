"""`lab distill --teacher RUN_ID`: train a student by online DAgger as its own MLflow run, linked to the teacher.

Logged: distill/action_mse and distill/latent_mse per iteration; student/tracking_lin_vel (mean episode
sum of the student's own rollouts); at the end student/tracking_ratio = the student's mean per-step
linear-velocity reward / the teacher's, both on the paper's command protocol with the same seed.
Artifacts: student/encoder.pt (history encoder weights + sizes).
"""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np
import torch

from lab import tracking
from lab.policies import load_policy
from lab.run_record import TAG, git_sha
from trainers.names import episode_sum_key
from trainers.student.dagger import DaggerConfig, History, Student, dagger_iteration

ACTION_MSE, LATENT_MSE = "distill/action_mse", "distill/latent_mse"
STUDENT_TRACKING, TRACKING_RATIO = "student/tracking_lin_vel", "student/tracking_ratio"


def _tracking_per_step(env, act, steps: int) -> float:
    """Mean per-step tracking_lin_vel reward of ``act(obs)`` over ``steps`` policy steps."""
    obs, total = env.get_observations(), 0.0
    with torch.no_grad():
        for _ in range(steps):
            obs, _, _, _ = env.step(act(obs))
            total += float(env.last_terms["tracking_lin_vel"].mean())
    return total / steps


def distill(teacher_run: str, cfg: DaggerConfig | None = None, num_envs: int = 256, seed: int = 0,
            eval_steps: int = 500, console: bool = True) -> str:
    cfg = cfg or DaggerConfig()
    env, _, tcfg, runner = load_policy(teacher_run, num_envs, (f"env.seed={seed}",))
    torch.manual_seed(seed)
    student = Student(runner.alg.get_policy(), cfg.history)
    opt = torch.optim.Adam(student.encoder.parameters(), lr=cfg.learning_rate)
    c = tracking.client()
    exp = tracking.experiment_id(tcfg.run.experiment)
    run_id = c.create_run(exp, run_name=f"student-{tcfg.run.config}-s{tcfg.run.seed}", tags={
        TAG + "kind": "student", TAG + "teacher": teacher_run, TAG + "config": tcfg.run.config,
        TAG + "seed": str(tcfg.run.seed), TAG + "profile": tcfg.run.profile, TAG + "git_sha": git_sha(),
        "mlflow.parentRunId": teacher_run}).info.run_id
    for k, v in {"iterations": cfg.iterations, "steps": cfg.steps, "epochs": cfg.epochs, "history": cfg.history,
                 "learning_rate": cfg.learning_rate, "num_envs": num_envs, "seed": seed}.items():
        c.log_param(run_id, f"distill.{k}", v)
    obs = env.get_observations()
    hist = History(num_envs, cfg.history, obs["policy"].shape[1])
    hist.reset(torch.arange(num_envs), obs["policy"])
    start = time.time()
    try:
        for it in range(cfg.iterations):
            obs, m = dagger_iteration(student, env, hist, obs, opt, cfg)
            metrics = {ACTION_MSE: m["action_mse"], LATENT_MSE: m["latent_mse"]}
            track = env.extras["log"].get(episode_sum_key("tracking_lin_vel"))
            if track is not None:
                metrics[STUDENT_TRACKING] = float(torch.as_tensor(track).mean())
            c.log_batch(run_id, metrics=[tracking.Metric(k, v, int(time.time() * 1000), it) for k, v in metrics.items()])
            if console:
                eta = (time.time() - start) / (it + 1) * (cfg.iterations - it - 1)
                print(f"distill it {it + 1:>4}/{cfg.iterations}  ETA {int(eta) // 60}:{int(eta) % 60:02d}  "
                      f"action_mse {m['action_mse']:.4f}  latent_mse {m['latent_mse']:.4f}", flush=True)
        # student vs teacher on the same commands (protocol) and seed
        ratio_env, teacher_policy, _, _ = load_policy(teacher_run, 16, (f"env.seed={seed}", "env.commands.mode=protocol"))
        teacher = _tracking_per_step(ratio_env, teacher_policy, eval_steps)
        ratio_env2, _, _, _ = load_policy(teacher_run, 16, (f"env.seed={seed}", "env.commands.mode=protocol"))
        h2 = History(16, cfg.history, ratio_env2.get_observations()["policy"].shape[1])
        h2.reset(torch.arange(16), ratio_env2.get_observations()["policy"])
        studentv = _tracking_per_step(ratio_env2, lambda o: student(h2.push(o["policy"]).clone()), eval_steps)
        c.log_metric(run_id, TRACKING_RATIO, studentv / max(teacher, 1e-9))
        c.log_metric(run_id, "student/tracking_per_step", studentv)
        c.log_metric(run_id, "teacher/tracking_per_step", teacher)
        folder = tempfile.mkdtemp(prefix="idh-student-")
        path = os.path.join(folder, "encoder.pt")
        torch.save({"format": "idh-student/1", "state_dict": student.encoder.state_dict(), "history": cfg.history,
                    "num_obs": student.encoder.num_obs, "latent_dim": student.encoder.latent_dim,
                    "teacher_run": teacher_run}, path)
        c.log_artifact(run_id, path, "student")
    except BaseException:
        c.set_terminated(run_id, "KILLED")
        raise
    c.set_terminated(run_id, "FINISHED")
    if console:
        print(f"student run {run_id}: tracking {studentv:.4f} per step vs teacher {teacher:.4f} "
              f"({100 * studentv / max(teacher, 1e-9):.0f}%)")
    return run_id
