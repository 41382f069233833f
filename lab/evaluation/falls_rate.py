"""The falls rate of several gait rollouts pooled, with its exact Poisson interval: information beside the walk
verdict, which judges each evaluation seed's rollout on its own.

A rollout of N robots for T s is N T / 60 robot-minutes, and its falls are a Poisson count F with mean
rate x robot-minutes. At the verdict's scale (256 robots x 5 s = 21.3 robot-minutes) the limit of 0.1 falls a
robot-minute is 2 falls, so a policy whose rate lies inside the limit still fails a seed often (BENCHMARKS.md,
"a6"). Pooling the seeds' rollouts gives the rate with an interval:

    rate = F / M,  95% interval [chi2(0.025; 2F) / 2, chi2(0.975; 2F + 2) / 2] / M

(Garwood's exact interval for a Poisson mean; the lower end is 0 when F = 0), F and M summed over the rollouts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2


@dataclass(frozen=True)
class FallsRate:
    falls: int
    robot_minutes: float
    rate: float  # falls a robot-minute
    low: float  # 95% interval
    high: float


def pooled_falls_rate(gaits: list[dict]) -> FallsRate | None:
    """The rate of the gait summaries' falls pooled (trainers.eval.gait's ``falls`` and ``robot_minutes``);
    None when a summary lacks them (one made before they were recorded) or there is none."""
    if not gaits or any("falls" not in g or "robot_minutes" not in g for g in gaits):
        return None
    falls = int(round(sum(g["falls"] for g in gaits)))
    minutes = float(sum(g["robot_minutes"] for g in gaits))
    low = chi2.ppf(0.025, 2 * falls) / 2.0 if falls else 0.0
    high = chi2.ppf(0.975, 2 * falls + 2) / 2.0
    return FallsRate(falls, minutes, falls / minutes, low / minutes, high / minutes)


def describe_pooled_falls(rate: FallsRate, seeds: int, limit: float) -> str:
    """One line: 'falls pooled over 3 seeds: 6 in 64.0 robot-minutes, 0.094 a robot-minute [95%: 0.034, 0.204]
    (limit 0.1; information, not the verdict)'."""
    return (f"falls pooled over {seeds} seed{'s' if seeds != 1 else ''}: {rate.falls} in {rate.robot_minutes:.1f} "
            f"robot-minutes, {rate.rate:.3f} a robot-minute [95%: {rate.low:.3f}, {rate.high:.3f}] (limit {limit}; "
            "information, not the verdict)")


def describe_fall_times(seconds: list[float], early_s: float) -> str:
    """One line: when the falls pooled over the seeds came, 'falls by time since spawn: median 0.86 s, 5 of 6 in the
    first 2 s' (no falls: 'no falls')."""
    if not seconds:
        return "falls by time since spawn: no falls"
    early = sum(t <= early_s for t in seconds)
    return (f"falls by time since spawn: median {float(np.median(seconds)):.2f} s, {early} of {len(seconds)} in the "
            f"first {early_s:g} s")
