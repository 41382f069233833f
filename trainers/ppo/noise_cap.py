"""Exploration-noise cap: a curriculum on the policy's action std (PPOConfig.noise_std_cap).

PPO learns the Gaussian policy's std (rsl-rl's ``GaussianDistribution``, started at ``init_noise_std``; under
v13 of the `cpu` profile it fell from 1.0 to ~0.46 over 301 iterations, BENCHMARKS.md). A cap c clamps the std
used for sampling and for the update's log-probabilities and KL: sigma = min(sigma_learned, c). No cap before
``window[0]``; from there c goes linearly from ``cap[0]`` to ``cap[1]`` at ``window[1]`` and stays there.
Evaluation uses the mean action, so the cap changes what training explores, never how a policy is run.
"""

from __future__ import annotations

import math

from trainers.env.curriculum import linear_ramp


def noise_std_cap(cap: tuple[float, float], window: tuple[int, int], iteration: int) -> float | None:
    """The cap on the action std at ``iteration``; None where none applies (cap (0, 0), or before window[0])."""
    if cap == (0.0, 0.0) or iteration < window[0]:
        return None
    return linear_ramp(iteration, window, cap[0], cap[1])


def check_noise_std_cap(cap: tuple[float, float], window: tuple[int, int]) -> str | None:
    """One line naming what is wrong with a (cap, window) pair, or None when it is usable."""
    if cap == (0.0, 0.0):
        return None
    if not all(math.isfinite(c) and c > 0 for c in cap):
        return f"ppo.noise_std_cap must be two stds > 0 (or 0,0 for no cap), got {cap[0]},{cap[1]}"
    return None  # the window's own range (0 <= first <= last) is declared beside PPOConfig's field


def set_std_upper(distribution, upper: float) -> None:
    """Clamp ``distribution``'s std to at most ``upper`` (rsl-rl 5.5.1's GaussianDistribution clamps its
    std parameter to ``std_range``, and its log parameter to ``log_std_range``, in every ``update``)."""
    distribution.std_range[1] = float(upper)
    distribution.log_std_range[1] = math.log(upper)
