"""Rollouts recorded step by step (``Trace``): a run's policy (or an exported student) on the paper's command
protocol, or a robot log through forward kinematics. What `lab replay` records in Rerun and `lab video` renders."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import torch

from reports.robot_log import RobotLog
from trainers.host import to_host
from trainers.names import REWARD_TERMS

ROBOT_OFFSET_Y = 1.0  # m between side-by-side robots


@dataclass
class Trace:
    """What one robot did, step by step (N steps)."""

    name: str
    dt: float
    xpos: np.ndarray  # (N, nbody, 3) world positions of the robot's bodies
    xquat: np.ndarray  # (N, nbody, 4) wxyz
    q: np.ndarray  # (N, 12)
    dq: np.ndarray
    q_des: np.ndarray
    tau: np.ndarray  # applied
    commands: np.ndarray  # (N, 3)
    tau_pred: np.ndarray | None = None  # ID head, (N, 12)
    base_vel: np.ndarray | None = None  # (N, 3) base frame
    rewards: dict[str, np.ndarray] = field(default_factory=dict)  # term -> (N,), weighted (w * dt * r)
    contacts: np.ndarray | None = None  # (N, 4) bool
    robot_xml: str | None = None  # the MJCF, for its visual meshes
    qpos: np.ndarray | None = None  # (N, nq) the robot's state, for rendering (lab/replay/video.py)



def rollout(run_ids: list[str], steps: int, seed: int = 0, envs: int = 1,
            student: str | None = None) -> tuple[list[Trace], mujoco.MjModel, object]:
    """Roll each run's policy out: ``envs`` robots per run, the paper's command protocol, the same seed.
    ``student``: an exported student's policy.onnx acts instead of the (one) run's teacher, in its env."""
    from lab.evaluation.policies import load_policy, robot_state

    traces, model, terrain = [], None, None
    for run_id in run_ids:
        env, policy, cfg, runner = load_policy(run_id, envs, (f"env.seed={seed}", "env.commands.mode=protocol",
                                                              "env.episode_length_s=1e9"))
        actor = runner.alg.get_policy()
        if student is not None:
            from lab.evaluation.evaluate import onnx_student

            policy = onnx_student(student)[2](env)
        model, terrain = env.model, env.terrain
        n, nb, k = steps, env.model.nbody, envs
        head = getattr(actor, "num_torques", 0) > 0 and student is None
        xpos, xquat = np.empty((n, k, nb, 3)), np.empty((n, k, nb, 4))
        rec = {name: np.empty((n, k, 12)) for name in ("q", "dq", "q_des", "tau", "tau_pred")}
        cmd, base_v, contacts = np.empty((n, k, 3)), np.empty((n, k, 3)), np.empty((n, k, 4), bool)
        qpos = np.empty((n, k, env.model.nq))
        rewards = {term: np.empty((n, k)) for term in REWARD_TERMS}
        # bound before the first step: a Batch fills a bound output field only in later steps (sharded_batch.py)
        env.sim.views("xpos"), env.sim.views("xquat")
        obs = env.get_observations()
        with torch.inference_mode():
            for i in range(steps):
                actions = policy(obs)
                if head:
                    rec["tau_pred"][i] = to_host(actor.torque_prediction)
                obs, _, _, _ = env.step(actions)
                xpos[i], xquat[i] = to_host(env.sim.views("xpos")[0]), to_host(env.sim.views("xquat")[0])
                qpos[i] = to_host(env.qpos)
                state = robot_state(env, obs)
                for f in ("q", "dq", "q_des", "tau"):
                    rec[f][i] = state[f]
                cmd[i], base_v[i] = state["cmd"], state["base_vel"]
                for term in REWARD_TERMS:  # w_i dt r_i with the run's weights (a term of weight 0 is not computed)
                    raw = env.last_terms.get(term)
                    rewards[term][i] = 0.0 if raw is None else to_host(raw) * env.weights[term] * env.dt
                contacts[i] = to_host(env.sensordata)[:, env.index.foot_contact[:, 0]] > 0
        for e in range(k):
            offset = len(traces) * ROBOT_OFFSET_Y
            t = Trace(f"{cfg.run.config}_{run_id[:6]}" + (f"_{e}" if k > 1 else ""), env.dt,
                      xpos[:, e].copy(), xquat[:, e].copy(), rec["q"][:, e], rec["dq"][:, e], rec["q_des"][:, e],
                      rec["tau"][:, e], cmd[:, e], rec["tau_pred"][:, e] if head else None, base_v[:, e],
                      {term: v[:, e] for term, v in rewards.items()}, contacts[:, e])
            t.xpos[..., 1] += offset
            t.robot_xml, t.qpos = cfg.env.robot.xml, qpos[:, e].copy()
            traces.append(t)
    return traces, model, terrain


def trace_from_log(log: RobotLog, xml: str | None = None) -> tuple[Trace, mujoco.MjModel]:
    """A Trace of a robot log; body poses from MuJoCo forward kinematics of the logged joint angles
    with the base held at its standing height (a log carries no base pose)."""
    from trainers.env.scene import compile_scene
    from trainers.env.terrain import Terrain, TerrainConfig
    from trainers.robot.model import ContactOptions

    scene = compile_scene(xml, ContactOptions(), Terrain.generate(TerrainConfig(kind="flat")))
    m, d = scene.model, mujoco.MjData(scene.model)
    q = log.joints("q")
    n = len(q)
    xpos, xquat = np.empty((n, m.nbody, 3)), np.empty((n, m.nbody, 4))
    for i in range(n):
        d.qpos[:] = m.qpos0
        d.qpos[2] = scene.stand_height
        d.qpos[scene.index.joint_qpos] = q[i]
        mujoco.mj_kinematics(m, d)
        xpos[i], xquat[i] = d.xpos, d.xquat
    f = log.frame
    base = f[["base_vx", "base_vy", "base_vz"]].to_numpy() if "base_vx" in f else None
    trace = Trace(f"{log.meta.configuration}_{log.meta.source}", log.dt, xpos, xquat, q, log.joints("dq"),
                  log.joints("q_des"), log.joints("tau"), f[["cmd_vx", "cmd_vy", "cmd_wz"]].to_numpy(),
                  base_vel=base)
    return trace, m
