"""Why an episode ends: each reason a plain batched function of the step, declared once here.

Shapes: N envs. An env's episode ends when any reason holds. ``time_out`` is not a failure (rsl-rl
bootstraps the value through it, ``extras["time_outs"]``); ``contact``, ``flipped`` and ``nan`` terminate.
In the log every finished episode has one reason (``REASONS``, ``exclusive_reasons``).
"""

from __future__ import annotations

import torch
from typing import Literal
from torch import Tensor

ContactBodies = Literal["base_thighs", "base"]  # EnvConfig.terminate_on: which bodies' contacts end an episode
REASONS = ("time_out", "contact", "flipped", "nan")  # the log's termination/<reason> keys, in precedence


def body_contact(base_force: Tensor, thigh_force: Tensor, threshold: float, bodies: str) -> Tensor:
    """(N,) bool: ||F_base|| > threshold, or (``bodies == "base_thighs"``) any thigh's ||F|| > threshold.
    base_force (N, 3), thigh_force (N, 4, 3) [N]; thigh contacts are penalised by the collision term either way."""
    contact = torch.linalg.vector_norm(base_force, dim=1) > threshold
    if bodies == "base_thighs":
        contact |= (torch.linalg.vector_norm(thigh_force, dim=2) > threshold).any(1)
    return contact


def flipped(projected_gravity: Tensor) -> Tensor:
    """(N,) bool: gravity points up in the base frame (g_z > 0: the base is past 90 degrees of tilt)."""
    return projected_gravity[:, 2] > 0.0


def time_out(episode_steps: Tensor, max_steps: int) -> Tensor:
    """(N,) bool: the episode reached its length (``episode_length_s`` in policy steps)."""
    return episode_steps >= max_steps


def exclusive_reasons(timed_out: Tensor, contact: Tensor, flip: Tensor, non_finite: Tensor) -> dict[str, Tensor]:
    """One reason per ended episode, keyed by ``REASONS``: a time-out first, then a contact, then a flip;
    ``nan`` (a non-finite state, reset by the env) is counted whatever else holds."""
    return {"time_out": timed_out, "contact": contact & ~timed_out & ~non_finite,
            "flipped": flip & ~contact & ~timed_out & ~non_finite, "nan": non_finite}
