"""Names shared by the training core and the reports: reward terms and metric keys, defined once.

Reward terms are listed in the order of the paper's reward table ("Active Reward Function
Components"); ``PAPER_LABELS`` gives the row names of its "Reward Improvements" table.
"""

from __future__ import annotations

REWARD_TERMS: tuple[str, ...] = (
    "tracking_lin_vel",
    "tracking_ang_vel",
    "orientation",
    "lin_vel_z",
    "ang_vel_xy",
    "base_height",
    "collision",
    "feet_slip",
    "torques",
    "dof_pos_limits",
    "dof_vel",
    "dof_acc",
    "power",
    "action_rate",
    "smoothness_1",
    "smoothness_2",
)
DYNAMICS_TERM = "dynamics"
"""The dynamics reward r_dyn = w_dyn * dt * ||tau_a - tau_p||^2, computed by the algorithm."""

PAPER_LABELS: dict[str, str] = {
    "tracking_lin_vel": "Tracking Linear Vel",
    "tracking_ang_vel": "Tracking Angular Vel",
    "orientation": "Orientation",
    "lin_vel_z": "Linear Velocity Z",
    "ang_vel_xy": "Angular Velocity XY",
    "base_height": "Base Height",
    "collision": "Collision",
    "feet_slip": "Feet Slip",
    "torques": "Torques",
    "dof_pos_limits": "DOF Pos Limits",
    "dof_vel": "DOF Velocity",
    "dof_acc": "DOF Acceleration",
    "power": "Power Consumption",
    "action_rate": "Action Rate",
    "smoothness_1": "Action Smoothness 1",
    "smoothness_2": "Action Smoothness 2",
    DYNAMICS_TERM: "Dynamics",
}

# Metric keys (slash-namespaced, as rsl-rl passes keys containing "/" through unchanged).
EPISODE_SUM_PREFIX = "episode_sum/"  # + term: mean over finished episodes of the term's episode sum
EPISODE_LENGTH = "episode/length_s"
TERMINATIONS_PREFIX = "termination/"  # + reason: share of finished episodes ending that way
NAN_RESETS = "env/nan_resets"  # envs reset this step because their physics state was not finite
TERRAIN_LEVEL = "curriculum/terrain_level"  # mean terrain level over all envs


def episode_sum_key(term: str) -> str:
    """Metric key of a reward term's mean episode sum."""
    return EPISODE_SUM_PREFIX + term
