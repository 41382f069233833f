"""`lab eval --run RUN_ID`: roll a trained policy out in MuJoCo and write a robot log (reports/robot_log.py).

One robot, 50 Hz, the paper's command protocol (0.6 m/s forward, switching to -0.6 and back every 5 s),
the run's own randomization and observation noise, seeded. Per policy step the log holds the joint
state after the step, the position targets the policy commanded, the mean applied torque, the command
and the base velocity. A fall resets the robot (as a real operator would) and the log goes on.
"""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd
import torch

from lab.policies import load_policy
from reports import robot_log as RL
from trainers.env.go2_env import quat_to_rotmat


def evaluate_run(run_id: str, steps: int = 10000, seed: int = 0, progress: bool = True) -> RL.RobotLog:
    env, policy, cfg, _ = load_policy(run_id, 1, (f"env.seed={seed}", "env.commands.mode=protocol",
                                                  "env.episode_length_s=1e9"))
    obs = env.get_observations()
    rows = {k: np.empty((steps, 12)) for k in RL.JOINT_FIELDS}
    cmd, base_v = np.empty((steps, 3)), np.empty((steps, 3))
    falls = 0
    with torch.inference_mode():
        for t in range(steps):
            obs, _, done, extras = env.step(policy(obs))
            rows["q"][t], rows["dq"][t] = env.qpos[0, env.index.joint_qpos], env.qvel[0, env.index.joint_dof]
            rows["q_des"][t], rows["tau"][t] = env.q_des[0], obs["tau_applied"][0].numpy()
            cmd[t] = env.commands.commands[0]
            base_v[t] = quat_to_rotmat(env.qpos[:1, 3:7])[0].T @ env.qvel[0, :3]
            falls += int(done[0] and not extras["time_outs"][0])
            if progress and (t + 1) % max(1, steps // 10) == 0:
                print(f"  eval: {t + 1}/{steps} steps, falls {falls}", file=sys.stderr)
    data = {"time": np.arange(steps) * env.dt}
    for f in RL.JOINT_FIELDS:
        for j, col in enumerate(RL.joint_columns(f)):
            data[col] = rows[f][:, j]
    for i, c in enumerate(RL.COMMAND_COLUMNS):
        data[c] = cmd[:, i]
    for i, c in enumerate(RL.BASE_VELOCITY_COLUMNS):
        data[c] = base_v[:, i]
    meta = RL.LogMeta(configuration=cfg.run.config, run_id=run_id, source="sim", rate_hz=1.0 / env.dt)
    return RL.RobotLog(meta, pd.DataFrame(data))
