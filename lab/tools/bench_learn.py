"""`lab bench learn`: wall time and env steps until a run tracks its velocity command with a real gait.

Tracking fraction at iteration i = episode_sum/tracking_lin_vel / (w * episode/length_s): the mean
per-step linear-velocity reward of the episodes that ended, as a share of its maximum 1.0 (w = the
term's weight; one step earns at most w * dt). ``time_to_tracking``: the first iteration whose fraction
reaches ``threshold`` and whether the end-of-run gait trots. The fraction saturates (and, with the
curricula, reads high while the warm start still helps), so ``bench_learn`` trains each configuration
through its profile and then runs ``lab walk-check`` on its checkpoints at each evaluation seed: the protocol speed error, the
gait and falls, and the minutes and env steps to the first checkpoint that walks.
"""

from __future__ import annotations

from lab.store import tracking
from lab.store.run_record import CONFIG_TAG
from trainers.env.rewards import resolve_weights
from trainers.eval.tracking import tracking_fraction
from trainers.names import COLLECTION_S, EPISODE_LENGTH, GAIT_PREFIX, LEARNING_S, episode_sum_key
from trainers.robot.constants import LEGS


def tracking_weight(params: dict[str, str]) -> float:
    """The resolved tracking_lin_vel weight of a run from its MLflow params (the flattened config records the
    weights it overrides, ``env.rewards.weights.<term>``)."""
    prefix = "env.rewards.weights."
    overrides = {k[len(prefix):]: float(v) for k, v in params.items() if k.startswith(prefix)}
    return resolve_weights(overrides)["tracking_lin_vel"]


def _history(c, run_id: str, key: str) -> dict[int, float]:
    return {m.step: m.value for m in c.get_metric_history(run_id, key)}


def time_to_tracking(run_id: str, threshold: float = 0.8) -> dict:
    """From a run's metrics: first iteration with tracking fraction >= threshold, its wall time and env steps."""
    c = tracking.client()
    run = tracking.get_run(run_id)
    params = run.data.params
    steps_per_it = int(params["env.num_envs"]) * int(params["ppo.num_steps_per_env"])
    weight = tracking_weight(params)
    track = _history(c, run_id, episode_sum_key("tracking_lin_vel"))
    length = _history(c, run_id, EPISODE_LENGTH)
    wall = {k: v + _history(c, run_id, LEARNING_S).get(k, 0.0) for k, v in _history(c, run_id, COLLECTION_S).items()}
    elapsed, reached, best = 0.0, None, 0.0
    for it in sorted(wall):
        elapsed += wall[it]
        frac = tracking_fraction(track.get(it), length.get(it), weight)
        if frac is not None:
            best = max(best, frac)
            if reached is None and frac >= threshold:
                reached = {"iteration": it + 1, "wall_s": round(elapsed, 1), "env_steps": (it + 1) * steps_per_it}
    learn_share = sum(_history(c, run_id, LEARNING_S).values()) / max(sum(wall.values()), 1e-9)
    m = run.data.metrics

    def gait(key: str) -> float | None:
        return m.get(GAIT_PREFIX + key)

    trots = bool(gait("trots") or 0.0)
    return {"run_id": run_id, "config": run.data.tags.get(CONFIG_TAG), "reached": reached,
            "best_tracking_fraction": round(best, 3), "total_wall_s": round(elapsed, 1),
            "update_share": round(learn_share, 3), "trots": trots, "walks": reached is not None and trots,
            "stance_slip_m_s": gait("stance_slip_m_s"), "stance_speed_m_s": gait("stance_speed_m_s"),
            "contact_fraction": {leg: gait(f"{leg}_contact_fraction") for leg in LEGS}}


def bench_learn(profile: str = "cpu", configs=("baseline", "no_aux", "with_aux"), seed: int = 0,
                threshold: float = 0.8, every: int = 1, eval_seeds: tuple[int, ...] = (0,),
                protocol_robots: int = 0) -> list[dict]:
    """Train each configuration once through its profile, then ``measure`` it."""
    from lab.config.presets import resolve
    from lab.training.train import train

    return [measure(train(resolve(name, profile, seed)), threshold, every, eval_seeds, protocol_robots)
            for name in configs]


def measure(run_id: str, threshold: float = 0.8, every: int = 1, eval_seeds: tuple[int, ...] = (0,),
            protocol_robots: int = 0, **check) -> dict:
    """``time_to_tracking`` of a run plus its walk check at each evaluation seed: per checked checkpoint and
    seed the protocol speed, gait and falls; ``first_walking`` (iteration, minutes, env steps) is the first
    checkpoint that walks at every seed, or None; ``end`` the last checkpoint's figures per seed (with the
    protocol over ``protocol_robots`` robots when > 0). ``check``: more of ``check_checkpoint``'s options
    (eval_steps, gait_envs)."""
    from lab.evaluation.walk_check import first_walking_at_every_seed, walk_check_seeds

    out = time_to_tracking(run_id, threshold)
    rows = walk_check_seeds(run_id, every, eval_seeds, protocol_robots=protocol_robots, **check)
    first = first_walking_at_every_seed(rows)
    out["first_walking"] = (None if first is None else
                            {k: first[k] for k in ("iteration", "minutes", "env_steps")})
    last = rows[-1]["iteration"]
    out["end"] = [{k: r[k] for k in ("seed", "speed", "gait", "walks", "speed_robots") if k in r}
                  for r in rows if r["iteration"] == last]
    out["checkpoints"] = [{"iteration": r["iteration"], "seed": r["seed"], "minutes": r["minutes"], "walks": r["walks"],
                           "speed_error": [round(x["error"], 3) for x in r["speed"]],
                           "stance_slip_m_s": round(r["gait"]["stance_slip_m_s"], 3),
                           "falls_per_env_minute": round(r["gait"]["falls_per_env_minute"], 3)} for r in rows]
    return out
