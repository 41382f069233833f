"""Which randomization draws make a trained teacher miss the commanded speed: protocol speed error by draw.

Runs `lab walk-check --protocol-robots`'s rollout (the paper's protocol, +0.6 then -0.6 m/s for 5 s each, cycled:
the default 1500 steps are 30 s; on N robots with
the paper's full ranges and the actuator model alone; env seed = seed + 2) and, per command, relates each
robot's settled speed error (base vx - command, after 1 s of the command) to its draws: the Pearson
correlation and the mean error in the lowest and highest third of each draw. Robots reset during the rollout
(a fall: new draws) are left out and counted.
Run: `python benchmarks/speed_breakdown.py RUN_ID [--robots 256] [--seed 0] [--steps 1500]`
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from lab.evaluation.walk_check import protocol_rollout_over_robots
from trainers.errors import UserInputError


def draw_features(draws: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """One scalar per robot and feature: COM x / y / z [m], foot friction and restitution draws, the mean
    motor strength over the 12 joints, the mean motor offset [rad]."""
    com = draws["com_displacement"]
    return {"com_x": com[:, 0], "com_y": com[:, 1], "com_z": com[:, 2], "friction": draws["friction"],
            "restitution": draws["restitution"], "strength_mean": draws["motor_strength"].mean(1),
            "offset_mean": draws["motor_offset"].mean(1)}


def breakdown(error: np.ndarray, features: dict[str, np.ndarray]) -> list[dict]:
    """Per feature: Pearson r between the feature and ``error`` (robots,), and the mean error of the robots
    in the feature's lowest and highest third (by rank)."""
    rows = []
    third = max(len(error) // 3, 1)
    for name, x in features.items():
        order = np.argsort(x, kind="stable")
        r = float(np.corrcoef(x, error)[0, 1]) if np.std(x) > 0 and np.std(error) > 0 else float("nan")
        rows.append({"feature": name, "r": r, "low_third_error": float(error[order[:third]].mean()),
                     "high_third_error": float(error[order[-third:]].mean()),
                     "low_third_max": float(x[order[third - 1]]), "high_third_min": float(x[order[-third]])})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("run_id")
    ap.add_argument("--robots", type=int, default=256)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=1500)
    args = ap.parse_args()
    if args.robots < 3:
        sys.exit(f"error: --robots {args.robots}: needs at least 3 robots (one per third)")
    try:
        per_robot, draws, reset = protocol_rollout_over_robots(args.run_id, None, args.robots, args.steps, args.seed)
    except UserInputError as exc:  # an unknown run: one line, like the lab commands
        sys.exit(f"error: {exc}")
    keep = ~reset
    print(f"{args.robots} robots, {int(reset.sum())} reset during the rollout (left out)")
    features = {k: v[keep] for k, v in draw_features(draws).items()}
    for c in sorted({r["cmd_vx"] for rows in per_robot for r in rows}):
        error = np.array([next(r["error"] for r in rows if r["cmd_vx"] == c)
                          for rows, k in zip(per_robot, keep) if k])
        print(f"command {c:+.1f} m/s: mean error {error.mean():+.3f}, robots within 0.1 {np.mean(abs(error) <= 0.1):.0%}")
        for row in breakdown(error, features):
            print(f"  {row['feature']:<13} r {row['r']:+.2f}  error low third {row['low_third_error']:+.3f} "
                  f"(<= {row['low_third_max']:+.3f}), high third {row['high_third_error']:+.3f} "
                  f"(>= {row['high_third_min']:+.3f})")


if __name__ == "__main__":
    main()
