"""Make actuator logs from the reference plant driving the GO2 in MuJoCo.

Each env stands on flat ground and tracks position targets q_des = q_default + a random excursion:
per joint a sum of three sines (amplitudes 0.05-0.8 rad, frequencies 0.3-6 Hz, redrawn every 2 s)
plus Gaussian jitter (std 0.05 rad), held for 4 substeps as a 50 Hz policy holds its targets; and
target jumps: every 0.25 s each joint, with probability 0.15, jumps to a uniform target in its range
widened by 1 rad each side (policies do ask for targets past the joint limits) for 0.25 s (large errors: torque saturation and speeds near the torque-speed limit). That covers loaded
stance, fast swings, target jumps and saturation. A robot that falls (base below
0.12 m or tilted past 60 degrees) is put back standing and starts a new segment. Rows are logged at
the physics rate (200 Hz).
"""

from __future__ import annotations

import sys

import mujoco
import mujoco.batch
import numpy as np
import pandas as pd

from trainers.actuator.logs import column
from trainers.actuator.plant import PlantParams, ReferencePlant
from trainers.env.scene import compile_scene
from trainers.env.terrain import Terrain, TerrainConfig
from trainers.robot import constants as C
from trainers.robot.model import ContactOptions


def generate_log(seconds: float = 60.0, num_envs: int = 16, seed: int = 0, xml_path: str | None = None,
                 params: PlantParams = PlantParams(), progress: bool = False) -> pd.DataFrame:
    """Simulate ``num_envs`` robots for ``seconds`` each; return the log as a DataFrame (see logs.py)."""
    scene = compile_scene(xml_path, ContactOptions(), Terrain.generate(TerrainConfig(kind="flat")))
    model, idx = scene.model, scene.index
    batch = mujoco.batch.Batch(model, nsim=num_envs)
    qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
    rng = np.random.default_rng(seed)
    vmax = np.array([C.VELOCITY_LIMIT[n] for n in C.JOINT_NAMES])
    plant = ReferencePlant(num_envs, idx.torque_limit, vmax, params, seed=seed)
    dt = model.opt.timestep
    steps = int(round(seconds / dt))
    all_ids = np.arange(num_envs)

    def stand(ids):
        batch.reset(ids)
        qpos[ids, 2] = scene.stand_height + 0.01
        qpos[ids, 7:] = model.qpos0[7:]
        qpos[np.ix_(ids, idx.joint_qpos)] = scene.default_q
        batch.forward(ids)
        plant.reset(ids, np.zeros((len(ids), 12)), np.zeros((len(ids), 12)))

    def draw_sines(n):
        return (rng.uniform(0.05, 0.8, (n, 12, 3)) / 3, rng.uniform(0.3, 6.0, (n, 12, 3)),
                rng.uniform(0, 2 * np.pi, (n, 12, 3)))

    stand(all_ids)
    amp, freq, phase = draw_sines(num_envs)
    segment = np.arange(num_envs)
    next_segment = num_envs
    t_local = np.zeros(num_envs)
    out = {k: np.empty((steps, num_envs, 12)) for k in ("q_des", "q", "dq", "tau")}
    seg_log = np.empty((steps, num_envs), dtype=np.int64)
    time_log = np.empty((steps, num_envs))
    lo, hi = idx.joint_range[:, 0], idx.joint_range[:, 1]
    for k in range(steps):
        if k % int(2.0 / dt) == 0 and k:
            amp, freq, phase = draw_sines(num_envs)
        if k % int(0.25 / dt) == 0:
            jumping = rng.random((num_envs, 12)) < 0.15
            jump_to = rng.uniform(lo - 1.0, hi + 1.0, (num_envs, 12))
        if k % 4 == 0:  # zero-order hold at the 50 Hz policy rate
            excursion = (amp * np.sin(2 * np.pi * freq * t_local[:, None, None] + phase)).sum(-1)
            excursion += rng.normal(0.0, 0.05, excursion.shape)
            q_des = np.where(jumping, jump_to, np.clip(scene.default_q + excursion, lo, hi))
        q, dq = qpos[:, idx.joint_qpos], qvel[:, idx.joint_dof]
        tau = np.clip(plant.torque(q_des - q, dq), -idx.torque_limit, idx.torque_limit)
        ctrl[:] = tau
        out["q_des"][k], out["q"][k], out["dq"][k], out["tau"][k] = q_des, q, dq, tau
        seg_log[k], time_log[k] = segment, t_local
        batch.step()
        t_local += dt
        w = qpos[:, 3]
        up_z = 1 - 2 * (qpos[:, 4] ** 2 + qpos[:, 5] ** 2)  # z of the body z-axis in world
        fallen = (qpos[:, 2] < 0.12) | (up_z < 0.5) | ~np.isfinite(qpos).all(1) | (np.abs(w) > 1.0 + 1e-6)
        if fallen.any():
            ids = np.where(fallen)[0]
            stand(ids)
            segment[ids] = np.arange(next_segment, next_segment + len(ids))
            next_segment += len(ids)
            t_local[ids] = 0.0
        if progress and k % max(1, steps // 10) == 0:
            print(f"  generate: {100 * k / steps:.0f}% ({k * num_envs * dt:.0f} s of robot time)", file=sys.stderr)
    cols = {"segment": seg_log.T.ravel(), "time": time_log.T.ravel()}
    for f, arr in out.items():
        flat = arr.transpose(1, 0, 2).reshape(-1, 12)
        for j, name in enumerate(C.JOINT_NAMES):
            cols[column(name, f)] = flat[:, j]
    df = pd.DataFrame(cols)
    return df.sort_values(["segment", "time"], kind="stable").reset_index(drop=True)
