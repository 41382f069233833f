"""The paper's reported numbers (Tables III and IV of "Dynamics Aware Quadrupedal Locomotion via Intrinsic
Dynamics Head"), keyed by this project's term and metric names, as (baseline, no_aux, with_aux).

Table III, "Reward Improvements with Dynamics Reward": episode sums "averaged over 5 runs", no intervals.
Table IV, "Performance Metrics Comparison on Real Robot": "10,000 policy steps of real robot data, averaged across
2 independent runs for each configuration", no intervals. Safe occupancy in %.
"""

from __future__ import annotations

CONFIGS = ("baseline", "no_aux", "with_aux")

# Table III's window. The paper gives Table III's episode sums "averaged over 5 runs" of its 5000-iteration training
# and no window; its text speaks of the converged behaviour. A cpu-profile teacher stops at its selected checkpoint,
# 241-361 iterations in, and its last curriculum (randomization ranges, iterations 130-230) ends just before: the
# last 50 iterations up to the selection run at the final weights and actuator and at >= 60% of the final ranges
# (most at 100%), while 100 would reach back to 12% of them. This is the one declaration: `lab report --last-k`'s
# default, the studies' objective.last_k default and RESULTS.md's sentence (a generated block) read it.
CONVERGED_WINDOW = 50

TABLE_III: dict[str, tuple[float, float, float]] = {
    "tracking_lin_vel": (16.90, 16.62, 16.58),
    "tracking_ang_vel": (7.63, 7.82, 7.55),
    "lin_vel_z": (-0.047, -0.018, -0.030),
    "ang_vel_xy": (-0.027, -0.023, -0.025),
    "power": (-0.053, -0.042, -0.044),
    "action_rate": (-1.45, -1.27, -1.23),
    "smoothness_1": (-0.56, -0.48, -0.46),
    "smoothness_2": (-1.09, -0.96, -0.90),
    "dof_vel": (-0.30, -0.25, -0.24),
    "dof_acc": (-1.60, -1.34, -1.27),
    "dof_pos_limits": (-0.16, -0.20, -0.21),
    "orientation": (-0.69, -0.67, -0.68),
    "base_height": (-0.65, -0.54, -0.56),
    "feet_slip": (-0.16, -0.14, -0.16),
    "collision": (-0.42, -0.37, -0.58),
    "torques": (-0.72, -0.57, -0.68),
}

TABLE_IV: dict[str, tuple[float, float, float]] = {
    "position_error_rms": (0.273, 0.230, 0.229),
    "torque_mean": (4.591, 3.822, 4.126),
    "torque_rate_rms": (124.3, 101.7, 96.0),
    "action_rate_rms": (22.6, 18.4, 17.6),
    "action_acc_rms": (967.0, 859.6, 684.6),
    "dof_vel_rms": (3.069, 2.583, 2.550),
    "mechanical_power": (16.680, 15.450, 14.548),
    "energy": (20681.0, 14596.0, 14887.0),
    "safe_occupancy": (88.88, 94.58, 94.31),
}
