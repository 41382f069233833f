"""`lab eval --run RUN_ID`: roll a trained policy out in MuJoCo and write a robot log (reports/robot_log.py).

One robot, 50 Hz, the paper's command protocol (0.6 m/s forward, switching to -0.6 and back every 5 s),
the run's own randomization and observation noise, seeded. Per policy step the log holds the joint
state after the step, the position targets the policy commanded, the mean applied torque, the command
and the base velocity. A fall resets the robot (as a real operator would) and the log goes on.
"""

from __future__ import annotations

import copy
import os
import sys

import numpy as np
import pandas as pd
import torch

from lab.evaluation.policies import load_policy, robot_state
from reports import robot_log as RL
from trainers.errors import UserInputError
from trainers.host import to_host

PROTOCOL = ("env.commands.mode=protocol", "env.episode_length_s=1e9")


def condition_label(overrides: tuple[str, ...] = (), robot_xml: str | None = None) -> str:
    """How an evaluation's conditions differ from the training's, for a robot log's configuration name
    (reports show each as its own column): '' for the training's own, else e.g.
    'with env.robot.actuator=pd, env.robot.kp=20, robot go2_pd.xml'."""
    parts = list(overrides) + ([f"robot {os.path.basename(robot_xml)}"] if robot_xml else [])
    return "with " + ", ".join(parts) if parts else ""


def evaluation_config(cfg, seed: int, overrides: tuple[str, ...] = (), robot_xml: str | None = None):
    """A run's config for a one-robot protocol evaluation under ``overrides`` (--set) and another robot model,
    validated as a training's would be (one line naming a bad key or value)."""
    from lab.config.overrides import apply_override
    from lab.config.presets import validate

    cfg = copy.deepcopy(cfg)
    cfg.env.num_envs = 1
    for o in (f"env.seed={seed}", *PROTOCOL, *overrides):
        apply_override(cfg, o)
    if robot_xml is not None:  # its contacts are prepared as for training when the env compiles it
        cfg.env.robot.xml = robot_xml
    validate(cfg)
    return cfg


def evaluate_run(run_id: str, steps: int = 10000, seed: int = 0, progress: bool = True,
                 overrides: tuple[str, ...] = (), robot_xml: str | None = None) -> RL.RobotLog:
    """A teacher run's policy in MuJoCo (privileged observations from the simulator), under the run's own
    conditions or ``overrides`` / ``robot_xml`` (sim2sim)."""
    from lab.store.run_record import load_run_config
    from trainers.env.go2_env import GO2Env

    _, policy, _, _ = load_policy(run_id, 1)
    cfg = evaluation_config(load_run_config(run_id)[0], seed, overrides, robot_xml)
    label = condition_label(overrides, robot_xml)
    return _rollout_log(GO2Env(cfg.env), policy, steps, " ".join(filter(None, (cfg.run.config, label))), run_id,
                        progress, "teacher")


POLICY_META_KEYS = {"student_run": str, "teacher_run": str, "configuration": str, "history_length": int,
                    "observation_layout": list}  # what sim2sim reads of policy.json (lab/training/export.py)


def read_policy_meta(policy_path: str) -> dict:
    """An exported student's policy.json beside ``policy_path``, its keys and types checked: one line naming the
    first that is not right."""
    import json

    from trainers.env.observations import POLICY_LAYOUT

    meta_path = os.path.join(os.path.dirname(os.path.abspath(policy_path)), "policy.json")
    if not (os.path.isfile(policy_path) and os.path.isfile(meta_path)):
        raise UserInputError(f"--policy {policy_path!r}: needs policy.onnx with its policy.json (from `lab export`)")
    try:
        with open(meta_path) as f:
            meta = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserInputError(f"{meta_path} is not readable JSON ({str(exc)[:80]}); export the student again "
                             f"(`lab export --run STUDENT --out DIR`)") from None
    if not isinstance(meta, dict):
        raise UserInputError(f"{meta_path} is not a policy description (a JSON object); export the student again")
    for key, kind in POLICY_META_KEYS.items():
        if not isinstance(meta.get(key), kind) or isinstance(meta.get(key), bool):
            raise UserInputError(f"{meta_path} has no {key} ({kind.__name__}); export the student again "
                                 f"(`lab export --run STUDENT --out DIR`)")
    if meta["history_length"] < 1:
        raise UserInputError(f"{meta_path}: history_length {meta['history_length']} must be >= 1")
    layout = [tuple(x) if isinstance(x, list) else x for x in meta["observation_layout"]]
    if layout != list(POLICY_LAYOUT):
        raise UserInputError(f"{meta_path}: observation_layout {_widths(meta['observation_layout'])} is not this "
                             f"env's {_widths(POLICY_LAYOUT)}; the student was exported for another observation")
    return meta


def _widths(layout) -> str:
    try:
        return "+".join(f"{name} {n}" for name, n in layout) + f" = {sum(n for _, n in layout)}"
    except (TypeError, ValueError):
        return repr(layout)[:80]


def _onnx_session(policy_path: str, meta: dict):
    """The ONNX graph of ``policy_path`` with its input checked against policy.json: (robots, history_length,
    observation width) in, (robots, 12) out. One line for a file that is no ONNX model or a graph that does not fit."""
    import onnxruntime

    try:
        sess = onnxruntime.InferenceSession(policy_path, providers=["CPUExecutionProvider"])
    except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own InvalidProtobuf, Fail, ... classes
        raise UserInputError(f"--policy {policy_path!r} is not an ONNX model onnxruntime can load "
                             f"({type(exc).__name__}); export the student again (`lab export`)") from None
    ins, outs = sess.get_inputs(), sess.get_outputs()
    width = sum(n for _, n in meta["observation_layout"])
    if len(ins) != 1 or ins[0].name != "obs_history" or len(ins[0].shape) != 3 \
            or list(ins[0].shape[1:]) != [meta["history_length"], width]:
        got = ", ".join(f"{i.name} {i.shape}" for i in ins)
        raise UserInputError(f"--policy {policy_path!r}: its graph takes {got}, policy.json says obs_history "
                             f"[robots, {meta['history_length']}, {width}] (history_length x observation_layout); "
                             f"export the student again")
    if len(outs) != 1 or len(outs[0].shape) != 2 or outs[0].shape[1] != 12:
        raise UserInputError(f"--policy {policy_path!r}: its graph gives {[(o.name, o.shape) for o in outs]}, not "
                             f"12 joint actions a robot")
    return sess


def onnx_student(policy_path: str):
    """(teacher's run config, policy.json metadata, ``policy_for``) of an exported student: ``policy_for(env)``
    runs policy.onnx through onnxruntime on the observation history of every robot of ``env``, a window that
    starts over from the current observation whenever a robot's episode does (its first step, and after a fall).
    The contract is checked first (``read_policy_meta``, ``_onnx_session``, and the env's observation width)."""
    from lab.store.run_record import load_run_config, store_id

    meta = read_policy_meta(policy_path)
    sess = _onnx_session(policy_path, meta)
    teacher = store_id(meta["teacher_run"])  # the run itself, or the one a results import made of it
    if teacher is None:
        raise UserInputError(f"--policy {policy_path!r}: its teacher run {meta['teacher_run']} is not in this store; "
                             f"`lab results import` the folder it was exported with")
    cfg, _ = load_run_config(teacher)
    T = int(meta["history_length"])
    zeros = meta.get("history_fill", "repeat") == "zeros"  # how the student's window starts (lab export)

    def policy_for(env):
        if env.num_obs["policy"] != sess.get_inputs()[0].shape[2]:
            raise UserInputError(f"--policy {policy_path!r} takes {sess.get_inputs()[0].shape[2]} observations a "
                                 f"step, this env gives {env.num_obs['policy']}")
        hist = np.zeros((env.num_envs, T, env.num_obs["policy"]), dtype=np.float32)

        def act(obs):
            o = to_host(obs["policy"]).astype(np.float32)
            hist[:, :-1] = hist[:, 1:].copy()
            hist[:, -1] = o
            fresh = to_host(env.episode_length_buf) == 0
            hist[fresh] = 0.0 if zeros else o[fresh, None]
            hist[fresh, -1] = o[fresh]
            return torch.from_numpy(sess.run(None, {"obs_history": hist})[0])

        return act

    return cfg, meta, policy_for


def evaluate_onnx(policy_path: str, steps: int = 10000, seed: int = 0, progress: bool = True,
                  overrides: tuple[str, ...] = (), robot_xml: str | None = None) -> RL.RobotLog:
    """sim2sim: an exported student (ONNX, observations only) through onnxruntime at 50 Hz, under its
    teacher's conditions or ``overrides`` / ``robot_xml``."""
    from trainers.env.go2_env import GO2Env

    cfg, meta, policy_for = onnx_student(policy_path)
    env = GO2Env(evaluation_config(cfg, seed, overrides, robot_xml).env)
    label = " ".join(filter(None, (meta["configuration"], condition_label(overrides, robot_xml))))
    return _rollout_log(env, policy_for(env), steps, label, meta["student_run"], progress, "student")


def _rollout_log(env, act, steps: int, configuration: str, run_id: str, progress: bool,
                 policy: str) -> RL.RobotLog:
    """Step ``act`` (the ``policy``: teacher or student) for ``steps`` policy steps and log robot 0."""
    obs = env.get_observations()
    rows = {k: np.empty((steps, 12)) for k in RL.JOINT_FIELDS}
    cmd, base_v = np.empty((steps, 3)), np.empty((steps, 3))
    falls = 0
    with torch.inference_mode():
        for t in range(steps):
            obs, _, done, extras = env.step(act(obs))
            state = robot_state(env, obs)
            for f in RL.JOINT_FIELDS:
                rows[f][t] = state[f][0]
            cmd[t], base_v[t] = state["cmd"][0], state["base_vel"][0]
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
    meta = RL.LogMeta(configuration=configuration, run_id=run_id, source="sim", rate_hz=1.0 / env.dt, policy=policy)
    frame = pd.DataFrame(data)
    frame.attrs["falls"] = falls  # resets of the robot on the way (not written to the file)
    return RL.RobotLog(meta, frame)
