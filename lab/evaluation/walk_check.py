"""`lab walk-check --run RUN_ID`: does a trained teacher walk? Checked at every saved checkpoint.

A checkpoint walks when, with the actuator model alone and the paper's full randomization ranges:
- it moves at the commanded speed: `lab eval`'s protocol (0.6 m/s forward, -0.6 back, 5 s each), after
  1 s of each command mean base vx within 0.1 m/s of the command, mean |vy| <= 0.1 m/s
  (reports.command_tracking), one randomized robot (env seed = the evaluation seed);
- it trots: every foot lifts, contact-point slip <= 0.15 m/s (trainers.eval.gait), over ``gait_envs``
  robots (env seed + 1) starting from a stand on the protocol's commands for ``gait_steps`` policy steps
  (250: its first 5 s, +0.6 m/s);
- it rarely falls: <= 0.1 falls a robot-minute (the same gait rollout).
Beside the verdict, ``training_gait`` (on request) is the same gait rollout on the run's own training
commands (env seed + 3): information, not part of ``walks``.
The report gives each checkpoint's training wall time and env steps, so "minutes to walking" is read
off the first checkpoint that walks. ``EVALUATION_SEEDS`` judge a teacher; a run that selects its checkpoint
on validation (``run.select_checkpoint``) uses another (``run.validation_seed``).
"""

from __future__ import annotations

import copy
import os
from collections.abc import Callable

import numpy as np
import torch

from lab.store import tracking
from lab.config.overrides import apply_override
from lab.config.schema import EVALUATION_SEEDS, TrainConfig
from lab.evaluation.evaluate import PROTOCOL
from lab.evaluation.policies import load_policy, robot_state
from lab.store.run_record import load_run_config, selected_checkpoint_name
from reports.command_tracking import MAX_LATERAL, MAX_SPEED_ERROR, command_tracking_arrays, tracks_commands
from trainers.env.go2_env import GO2Env
from trainers.errors import UserInputError
from trainers.eval.gait import PAPER_GAIT, describe_footfalls, footfalls_of, measure_gait
from trainers.host import to_host
from trainers.names import COLLECTION_S, LEARNING_S
from trainers.ppo.runner import checkpoints

MAX_FALLS_PER_MINUTE = 0.1
# DomainRandomizer's per-env draws (trainers/env/randomization.py)
DRAWS = ("com_displacement", "motor_strength", "motor_offset", "friction", "restitution")


def env_for_check(cfg: TrainConfig, num_envs: int, seed: int, overrides: tuple[str, ...] = ()) -> GO2Env:
    """A fresh env of ``cfg`` (copied, not changed) with ``num_envs`` robots, env seed ``seed`` and overrides."""
    cfg = copy.deepcopy(cfg)
    cfg.env.num_envs, cfg.env.seed = num_envs, seed
    for o in overrides:
        apply_override(cfg, o)
    return GO2Env(cfg.env)


def check_policy(cfg: TrainConfig, policy_for: Callable[[GO2Env], Callable], seed: int = 0, eval_steps: int = 1500,
                 gait_envs: int = 256, gait_steps: int = 250, training_gait: bool = False,
                 protocol_robots: int = 1) -> dict:
    """Speed tracking, gait and falls (module doc) of a policy under ``cfg`` (a run's resolved config) at one
    evaluation seed; ``policy_for(env)`` gives the policy acting in that env (a teacher's inference policy
    serves every env; a student's history is per env). ``walks`` combines the three criteria. With
    ``protocol_robots`` > 1 the protocol runs that many robots at once, each judged as the one robot is
    (``speed`` is the first's; ``robots_tracking`` counts those that track; speed passes when all do)."""
    env = env_for_check(cfg, protocol_robots, seed, PROTOCOL)
    per_robot, _ = protocol_rollout(env, policy_for(env), eval_steps)
    gait_env = env_for_check(cfg, gait_envs, seed + 1, PROTOCOL)
    fall_seconds: list[float] = []
    gait = measure_gait(policy_for(gait_env), gait_env, gait_steps, fall_seconds)
    robots_tracking = sum(tracks_commands(rows) for rows in per_robot)
    speed_ok = robots_tracking == protocol_robots
    falls_ok = gait["falls_per_env_minute"] <= MAX_FALLS_PER_MINUTE
    out = {"speed": per_robot[0], "gait": gait, "tracks_speed": speed_ok, "trots": bool(gait["trots"]),
           "few_falls": falls_ok, "walks": speed_ok and bool(gait["trots"]) and falls_ok,
           "robots_tracking": robots_tracking, "protocol_robots": protocol_robots, "fall_seconds": fall_seconds,
           "footfalls": footfalls_of(gait)}
    out["paper_gait"] = out["footfalls"] == PAPER_GAIT
    if protocol_robots > 1:
        out["speed_robots"] = summarize_over_robots(per_robot)
    if training_gait:
        train_env = env_for_check(cfg, gait_envs, seed + 3)
        out["training_gait"] = measure_gait(policy_for(train_env), train_env, gait_steps)
    return out


def describe_paper_gait(rows: list[dict]) -> str:
    """One line beside the verdict: the footfall pattern at each seed and whether it is the paper's trot at every
    one, e.g. 'footfalls: trot, trot, mixed at seeds 0, 1, 2: not the paper's trot at every seed'."""
    patterns = [r["footfalls"] for r in rows]
    every = all(r["paper_gait"] for r in rows) and bool(rows)
    verdict = "the paper's trot at every seed" if every else "not the paper's trot at every seed"
    return f"footfalls: {', '.join(patterns)} at seeds {', '.join(str(r['seed']) for r in rows)}: {verdict}"


PROTOCOL_PREFIX = "walk/protocol/"  # metrics of a verdict's protocol rollout, one step per evaluation seed


def speed_metrics(row: dict) -> dict[str, float]:
    """A ``check_policy`` row's protocol speeds as metrics (``PROTOCOL_PREFIX`` + forward|backward + _vx or
    _abs_vy: the settled mean base vx and mean |vy| of the one robot for the +/- command): the verdict's
    numbers, so a run's record says by how much a speed passed or failed."""
    out = {}
    for r in row["speed"]:
        direction = "forward" if r["cmd_vx"] > 0 else "backward" if r["cmd_vx"] < 0 else "standing"
        out[f"{PROTOCOL_PREFIX}{direction}_vx"] = float(r["base_vx"])
        out[f"{PROTOCOL_PREFIX}{direction}_abs_vy"] = float(r["abs_vy"])
    return out


def check_checkpoint(run_id: str, checkpoint: str, eval_steps: int = 1500, gait_envs: int = 256,
                     gait_steps: int = 250, seed: int = 0, protocol_robots: int = 0,
                     overrides: tuple[str, ...] = ()) -> dict:
    """``check_policy`` of a run's checkpoint, in the run's config with ``overrides`` (``--set`` style) applied.
    With ``protocol_robots`` > 0 the row also carries ``speed_robots`` (``protocol_speed_over_robots``):
    information beside the one-robot verdict, not part of it."""
    env, policy, cfg, _ = load_policy(run_id, 1, overrides, checkpoint)
    out = check_policy(cfg, lambda _env: policy, seed, eval_steps, gait_envs, gait_steps)
    if protocol_robots > 0:
        out["speed_robots"] = protocol_speed_over_robots(run_id, checkpoint, protocol_robots, eval_steps, seed,
                                                         overrides)
    return out


def walk_check_onnx(policy_path: str, seeds: tuple[int, ...] = EVALUATION_SEEDS,
                    on_row: Callable[[dict], None] | None = None, eval_steps: int = 1500, gait_envs: int = 256,
                    gait_steps: int = 250) -> list[dict]:
    """``check_policy`` of an exported student (``lab.evaluation.evaluate.onnx_student``: observations only, through
    onnxruntime) under its teacher's config, one row per evaluation seed (with ``seed`` and ``policy``)."""
    from lab.evaluation.evaluate import onnx_student

    cfg, meta, policy_for = onnx_student(policy_path)
    out = []
    for seed in seeds:
        row = {"seed": seed, "policy": policy_path,
               **check_policy(cfg, policy_for, seed, eval_steps, gait_envs, gait_steps)}
        out.append(row)
        if on_row is not None:
            on_row(row)
    return out


def protocol_speed_over_robots(run_id: str, checkpoint: str, robots: int, eval_steps: int = 1500,
                               seed: int = 0, overrides: tuple[str, ...] = ()) -> list[dict]:
    """`lab eval`'s protocol on ``robots`` randomized robots at once (other draws than the one-robot check's;
    env seed ``seed + 2``), each robot's speed read by ``command_tracking`` as for one robot. One row per
    command: cmd_vx, the mean / min / max over robots of the settled base vx, the mean of |vy|, and
    ``share_tracking``, the share of robots within 0.1 m/s of the command with |vy| <= 0.1 m/s."""
    return summarize_over_robots(protocol_rollout_over_robots(run_id, checkpoint, robots, eval_steps, seed,
                                                              overrides)[0])


def protocol_rollout_over_robots(run_id: str, checkpoint: str | None, robots: int, eval_steps: int = 1500,
                                 seed: int = 0, overrides: tuple[str, ...] = ()) -> tuple[list[list[dict]], dict[str, np.ndarray], np.ndarray]:
    """The rollout of ``protocol_speed_over_robots``: (each robot's ``command_tracking`` rows, the robots'
    randomization draws at the start (name -> (robots, ...) copies of ``DomainRandomizer``'s arrays), and
    ``reset`` (robots,) bool: the robot was reset (fell) during the rollout, so its later draws differ)."""
    env, policy, cfg, _ = load_policy(run_id, robots, (*overrides, f"env.seed={seed + 2}", *PROTOCOL), checkpoint)
    r = env.randomizer
    draws = {name: to_host(getattr(r, name)).copy() for name in DRAWS}
    per_robot, reset = protocol_rollout(env, policy, eval_steps)
    return per_robot, draws, reset


def protocol_rollout(env: GO2Env, act, steps: int) -> tuple[list[list[dict]], np.ndarray]:
    """``act`` for ``steps`` policy steps of ``env`` (on the protocol's commands): each robot's
    ``command_tracking`` rows, and (robots,) bool: the robot was reset (fell) on the way."""
    robots = env.num_envs
    cmd, vel = np.empty((steps, robots, 2)), np.empty((steps, robots, 2))
    reset = np.zeros(robots, dtype=bool)
    obs = env.get_observations()
    with torch.inference_mode():
        for t in range(steps):
            obs, _, dones, _ = env.step(act(obs))
            reset |= to_host(dones).astype(bool)
            state = robot_state(env, obs)
            cmd[t], vel[t] = state["cmd"][:, :2], state["base_vel"][:, :2]
    time = np.arange(steps) * env.dt
    return [command_tracking_arrays(time, cmd[:, i], vel[:, i]) for i in range(robots)], reset


def summarize_over_robots(per_robot: list[list[dict]]) -> list[dict]:
    """``command_tracking`` rows of several robots -> one row per cmd_vx (``protocol_speed_over_robots``)."""
    rows = []
    for c in sorted({r["cmd_vx"] for rows_i in per_robot for r in rows_i}):
        got = [r for rows_i in per_robot for r in rows_i if r["cmd_vx"] == c]
        vx = np.array([r["base_vx"] for r in got])
        ok = [abs(r["error"]) <= MAX_SPEED_ERROR and r["abs_vy"] <= MAX_LATERAL for r in got]
        rows.append({"cmd_vx": c, "mean_vx": float(vx.mean()), "min_vx": float(vx.min()), "max_vx": float(vx.max()),
                     "mean_abs_vy": float(np.mean([r["abs_vy"] for r in got])),
                     "share_tracking": float(np.mean(ok)), "robots": len(got)})
    return rows


def walk_check(run_id: str, every: int = 1, on_row: Callable[[dict], None] | None = None, **kwargs) -> list[dict]:
    """``check_checkpoint`` for every ``every``-th saved checkpoint of a run (the last and the selected one
    always, ``selected`` true for the latter; model_0, saved after the first update, only when ``every`` is 1),
    in order, each with its iteration, the training wall time up to it [s] and its env steps; ``on_row`` hears each row as soon as it is measured."""
    cfg, local = load_run_config(run_id)
    found = checkpoints(local)
    if not found:
        raise UserInputError(f"run {run_id!r} has no checkpoint in {local}")
    selected = selected_checkpoint_name(run_id)
    chosen = [p for i, p in enumerate(found) if (i % every == 0 and (i > 0 or every == 1)) or i == len(found) - 1
              or os.path.basename(p) == selected]
    c = tracking.client()
    wall = {m.step: m.value for m in c.get_metric_history(run_id, COLLECTION_S)}
    for m in c.get_metric_history(run_id, LEARNING_S):
        wall[m.step] = wall.get(m.step, 0.0) + m.value
    steps_per_it = cfg.env.num_envs * cfg.ppo.num_steps_per_env
    out = []
    for path in chosen:
        it = int(os.path.basename(path)[6:-3])
        row = {"iteration": it + 1, "minutes": round(sum(v for k, v in wall.items() if k <= it) / 60, 2),
               "env_steps": (it + 1) * steps_per_it, "selected": os.path.basename(path) == selected,
               **check_checkpoint(run_id, path, **kwargs)}
        out.append(row)
        if on_row is not None:
            on_row(row)
    return out


def walk_check_seeds(run_id: str, every: int = 1, seeds: tuple[int, ...] = (0,),
                     on_row: Callable[[dict], None] | None = None, **kwargs) -> list[dict]:
    """``walk_check`` at each evaluation seed (new robots, randomization draws and noise per seed: one
    seed's verdict can flip at the criteria's margins). Rows per checkpoint in order, each with its
    ``seed``; a checkpoint walks when it walks at every seed (``first_walking_at_every_seed``).
    ``on_row`` hears each row (with its seed) as soon as it is measured: seed by seed, then by checkpoint."""
    out = []
    for seed in seeds:
        heard = None if on_row is None else (lambda row, s=seed: on_row({**row, "seed": s}))
        out += [{**row, "seed": seed} for row in walk_check(run_id, every, heard, seed=seed, **kwargs)]
    return sorted(out, key=lambda r: (r["iteration"], r["seed"]))


def first_walking_at_every_seed(rows: list[dict]) -> dict | None:
    """The first checkpoint whose rows (one per seed) all walk, or None."""
    by_it: dict[int, list[dict]] = {}
    for row in rows:
        by_it.setdefault(row["iteration"], []).append(row)
    return next((group[0] for _, group in sorted(by_it.items()) if all(r["walks"] for r in group)), None)


def describe(row: dict) -> str:
    """One line per checkpoint."""
    speed = ", ".join(f"{r['cmd_vx']:+.1f}->{r['base_vx']:+.2f}" for r in row["speed"])
    worst = max(row["speed"], key=lambda r: r["abs_vy"], default=None)  # the command with the most lateral speed
    vy = f"|vy| {worst['abs_vy']:.2f} (drift {worst['drift_vy']:+.2f})" if worst else "|vy| nan"
    g = row["gait"]
    contact = "/".join(f"{g[leg + '_contact_fraction']:.2f}" for leg in ("FL", "FR", "RL", "RR"))
    seed = f"seed {row['seed']}  " if "seed" in row else ""
    mark = "  (the run's selected checkpoint)" if row.get("selected") else ""
    robots = ""
    if row.get("speed_robots"):  # information beside the verdict: the protocol on many robots
        robots = f"  protocol over {row['speed_robots'][0]['robots']} robots: " + ", ".join(
            f"{r['cmd_vx']:+.1f}->{r['mean_vx']:+.2f} ({r['min_vx']:+.2f}..{r['max_vx']:+.2f}, "
            f"{r['share_tracking']:.0%} within)" for r in row["speed_robots"])
    spent = f"{row['minutes']:5.1f} min  {row['env_steps'] / 1e6:5.2f} M  " if "minutes" in row else ""
    head = f"it {row['iteration']:>4}  " if "iteration" in row else ""
    return (f"{head}{seed}{spent}vx {speed}  "
            f"{vy}  contact {contact}  slip {g['stance_slip_m_s']:.2f} (transitions {g['transition_slip_m_s']:.2f} "
            f"x {g['transition_share']:.0%}, mid-stance {g['mid_stance_slip_m_s']:.2f})  "
            f"falls {g['falls_per_env_minute']:.2f}/min  {describe_footfalls(g)}  walks: {'yes' if row['walks'] else 'no'}"
            f"{mark}{robots}")
