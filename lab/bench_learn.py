"""`lab bench learn`: wall time and env steps until a run tracks its velocity command with a real gait.

Tracking fraction at iteration i = episode_sum/tracking_lin_vel / (w * episode/length_s): the mean
per-step linear-velocity reward of the episodes that ended, as a share of its maximum 1.0 (w = the
term's weight; one step earns at most w * dt). A run counts once its tracking fraction reaches
``threshold`` (0.8) and its end-of-run gait trots (every foot lifts, contact-point slip <= 0.15 m/s):
``walks`` = reached and trots. ``bench_learn`` stops each training at the threshold.
"""

from __future__ import annotations

from lab import tracking
from trainers.env.rewards import PAPER_WEIGHTS
from trainers.names import COLLECTION_S, EPISODE_LENGTH, GAIT_PREFIX, LEARNING_S, episode_sum_key
from trainers.robot.constants import LEGS


def tracking_fraction(episode_sum: float | None, episode_length_s: float | None) -> float | None:
    """Mean per-step linear-velocity reward as a share of its maximum: sum / (w * length) (module doc);
    None when no episode ended in the iteration (no sum logged, or zero length)."""
    if episode_sum is None or not episode_length_s or episode_length_s <= 0:
        return None
    return episode_sum / (PAPER_WEIGHTS["tracking_lin_vel"] * episode_length_s)


def _history(c, run_id: str, key: str) -> dict[int, float]:
    return {m.step: m.value for m in c.get_metric_history(run_id, key)}


def time_to_tracking(run_id: str, threshold: float = 0.8) -> dict:
    """From a run's metrics: first iteration with tracking fraction >= threshold, its wall time and env steps."""
    c = tracking.client()
    run = c.get_run(run_id)
    params = run.data.params
    steps_per_it = int(params["env.num_envs"]) * int(params["ppo.num_steps_per_env"])
    track = _history(c, run_id, episode_sum_key("tracking_lin_vel"))
    length = _history(c, run_id, EPISODE_LENGTH)
    wall = {k: v + _history(c, run_id, LEARNING_S).get(k, 0.0) for k, v in _history(c, run_id, COLLECTION_S).items()}
    elapsed, reached, best = 0.0, None, 0.0
    for it in sorted(wall):
        elapsed += wall[it]
        frac = tracking_fraction(track.get(it), length.get(it))
        if frac is not None:
            best = max(best, frac)
            if reached is None and frac >= threshold:
                reached = {"iteration": it + 1, "wall_s": round(elapsed, 1), "env_steps": (it + 1) * steps_per_it}
    learn_share = sum(_history(c, run_id, LEARNING_S).values()) / max(sum(wall.values()), 1e-9)
    m = run.data.metrics

    def gait(key: str) -> float | None:
        return m.get(GAIT_PREFIX + key)

    trots = bool(gait("trots") or 0.0)
    return {"run_id": run_id, "config": run.data.tags.get("idh.config"), "reached": reached,
            "best_tracking_fraction": round(best, 3), "total_wall_s": round(elapsed, 1),
            "update_share": round(learn_share, 3), "trots": trots, "walks": reached is not None and trots,
            "stance_slip_m_s": gait("stance_slip_m_s"), "stance_speed_m_s": gait("stance_speed_m_s"),
            "contact_fraction": {leg: gait(f"{leg}_contact_fraction") for leg in LEGS}}


def bench_learn(profile: str = "cpu", configs=("baseline", "no_aux", "with_aux"), seed: int = 0,
                threshold: float = 0.8) -> list[dict]:
    """Train each configuration once, stopping at the first iteration that reaches ``threshold``
    (``run.stop_at_tracking``; the profile's iterations are the cap), and measure it: the gait figures
    are then the gait of the policy that reached the threshold."""
    from lab.config.presets import resolve
    from lab.train import train

    return [time_to_tracking(train(resolve(name, profile, seed, [f"run.stop_at_tracking={threshold}"])), threshold)
            for name in configs]
