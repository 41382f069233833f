"""The tracking fraction: how much of the linear-velocity term's maximum an iteration's episodes earned."""

from __future__ import annotations


def tracking_fraction(episode_sum: float | None, episode_length_s: float | None, weight: float) -> float | None:
    """Mean per-step linear-velocity reward as a share of its maximum: sum / (w * length), with ``episode_sum`` an
    iteration's mean episode sum of tracking_lin_vel (each step's w * dt * r, r <= 1), ``episode_length_s`` its
    mean episode length [s] and w the run's resolved weight of the term; None when no episode ended in the
    iteration (no sum logged, or zero length)."""
    if episode_sum is None or not episode_length_s or episode_length_s <= 0:
        return None
    return episode_sum / (weight * episode_length_s)
