"""Names shared by the training core and the reports: reward terms and metric keys.

The reward terms' names and row labels come from their one declaration, ``trainers.env.rewards.TERMS`` (in
the order of the paper's reward table, "Active Reward Function Components"); ``PAPER_LABELS`` gives the row
names of its "Reward Improvements" table.
"""

from __future__ import annotations

from trainers.env.rewards import TERMS

REWARD_TERMS: tuple[str, ...] = tuple(t.name for t in TERMS if t.paper)  # the paper's 16, its table's order
SHAPING_TERMS: tuple[str, ...] = tuple(t.name for t in TERMS if not t.paper)
"""Shaping terms outside the paper's table: weight 0 (off) unless a profile or ``--set
env.rewards.weights.<term>=W`` sets one; reported as their own rows, marked as not the paper's."""
ENV_TERMS: tuple[str, ...] = REWARD_TERMS + SHAPING_TERMS  # every term the env computes, in this order
DYNAMICS_TERM = "dynamics"
"""The dynamics reward r_dyn = w_dyn * dt * ||tau_a - tau_p||^2, computed by the algorithm."""

PAPER_LABELS: dict[str, str] = {**{t.name: t.label for t in TERMS if t.paper}, DYNAMICS_TERM: "Dynamics",
                                **{t.name: t.label for t in TERMS if not t.paper}}
"""Row names of the reward table (the paper's "Reward Improvements" names for its terms)."""

# Metric keys (slash-namespaced, as rsl-rl passes keys containing "/" through unchanged).
EPISODE_SUM_PREFIX = "episode_sum/"  # + term: mean over finished episodes of the term's episode sum
EPISODE_LENGTH = "episode/length_s"
TERMINATIONS_PREFIX = "termination/"  # + reason: share of finished episodes ending that way
NAN_RESETS = "env/nan_resets"  # envs reset this step because their physics state was not finite
TERRAIN_LEVEL = "curriculum/terrain_level"  # mean terrain level over all envs
PENALTY_SCALE = "curriculum/penalty_scale"  # factor on the penalty weights in the reward (0 -> 1)
ASSIST_KP = "curriculum/assist_kp"  # kp_a of the stiffness warm start [N m/rad] (0 = the actuator model alone)
ASSIST_KD = "curriculum/assist_kd"  # kd_a [N m s/rad]
DR_SCALE = "curriculum/dr_scale"  # share of the randomization ranges (1 = the configured, paper's ranges)
COMMAND_SCALE = "curriculum/command_scale"  # share of the command ranges drawn from
NOISE_STD_CAP = "curriculum/noise_std_cap"  # upper bound on the policy's action std, while one applies
CLIPPED_FRACTION = "reward/clipped_fraction"  # share of steps whose total reward was clipped to zero
DYNAMICS_REWARD_SHARE = "dynamics/reward_share"  # |r_dyn episode sum| / sum of |episode sums| of all terms
UNCLIPPED_REWARD = "reward_before_clip"  # extras key (not a metric): env total before its clip at zero


def episode_sum_key(term: str) -> str:
    """Metric key of a reward term's mean episode sum."""
    return EPISODE_SUM_PREFIX + term

# Training metrics (MLflow keys), one per quantity. The MLflow writer maps rsl-rl's logger tags onto
# them (``RSL_LOGGER_TAGS``); env and algorithm extras already use these namespaces.
LOSS_SURROGATE = "loss/surrogate"
LOSS_VALUE = "loss/value"
LOSS_ENTROPY = "loss/entropy"
LOSS_DYNAMICS = "loss/dynamics"  # alpha_dyn * mean ||tau_a - tau_p||^2 over update minibatches
LOSS_SYMMETRY = "loss/symmetry"  # MSE of mu(mirror(o)) and mirror(mu(o)), with ppo.symmetry_augmentation (not in the loss)
TORQUE_PREDICTION_ERROR = "dynamics/torque_prediction_error"  # mean ||tau_a - tau_p||^2 [N^2 m^2], update
TORQUE_ERROR_ROLLOUT = "dynamics/torque_error_rollout"  # the same on rollout steps
LEARNING_RATE = "train/learning_rate"
ACTION_STD = "train/action_std"
MEAN_REWARD = "train/mean_reward"  # mean total episode reward (env terms + dynamics reward)
MEAN_EPISODE_LENGTH = "train/mean_episode_length"  # policy steps
ENV_STEPS_PER_S = "perf/env_steps_per_s"  # collection + learning
COLLECTION_S = "perf/collection_s"  # wall time of one iteration's rollout
LEARNING_S = "perf/learning_s"  # wall time of one iteration's PPO update
GAIT_PREFIX = "gait/"  # end-of-run gait figures (see trainers/eval/gait.py)

RSL_LOGGER_TAGS: dict[str, str | None] = {
    "Loss/surrogate": LOSS_SURROGATE,
    "Loss/value": LOSS_VALUE,
    "Loss/entropy": LOSS_ENTROPY,
    "Loss/dynamics": LOSS_DYNAMICS,
    "Loss/symmetry": LOSS_SYMMETRY,
    "Loss/torque_prediction_error": TORQUE_PREDICTION_ERROR,
    "Loss/learning_rate": LEARNING_RATE,
    "Policy/mean_std": ACTION_STD,
    "Perf/total_fps": ENV_STEPS_PER_S,
    "Perf/collection_time": COLLECTION_S,
    "Perf/learning_time": LEARNING_S,
    "Train/mean_reward": MEAN_REWARD,
    "Train/mean_episode_length": MEAN_EPISODE_LENGTH,
    "Train/mean_reward/time": None,  # indexed by seconds, not iterations: not logged
    "Train/mean_episode_length/time": None,
}
