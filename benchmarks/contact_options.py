"""Compare MuJoCo contact/solver options for the GO2 env: speed and contact realism, one table.

For each option set: full env throughput under the benchmark's walking-like actions (lab.tools.bench),
the mean speed of feet while in contact (sliding; lower is more realistic for rubber feet on ground)
and their mean penetration (soft-contact depth). Run: `python benchmarks/contact_options.py [--envs N]`.
"""

from __future__ import annotations

import argparse
import json

from lab.tools.bench import bench_env
from trainers.robot.model import ContactOptions

OPTION_SETS = {
    "elliptic, impratio 1, 10/10 it (default)": ContactOptions(),
    "elliptic, impratio 1, 4/4 it": ContactOptions(iterations=4, ls_iterations=4),
    "elliptic, impratio 1, 50/50 it": ContactOptions(iterations=50, ls_iterations=50),
    "elliptic, impratio 100, 10/10 it (Menagerie)": ContactOptions(impratio=100.0),
    "elliptic, impratio 1, foot condim 6": ContactOptions(foot_condim=6),
    "pyramidal, impratio 1, 10/10 it": ContactOptions(cone="pyramidal"),
    "pyramidal, impratio 1, 4/4 it": ContactOptions(cone="pyramidal", iterations=4, ls_iterations=4),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, default=512)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--terrain", default="flat")
    args = ap.parse_args()
    print(f"| options ({args.envs} envs, {args.terrain}) | env steps/s | raw physics steps/s | stance foot speed [m/s] "
          "| stance foot depth [mm] | NaN resets |")
    print("|---|---|---|---|---|---|")
    for name, opts in OPTION_SETS.items():
        r = bench_env(args.envs, args.terrain, args.seconds, progress=False, sim=opts)
        print(f"| {name} | {r['env_steps_per_s']:,.0f} | {r['raw_physics_env_steps_per_s']:,.0f} | "
              f"{r['stance_foot_speed_m_s']:.3f} | {r['stance_foot_depth_mm']:.2f} | {r['nan_resets']} |", flush=True)
        print("<!-- " + json.dumps({"options": name, **r}) + " -->", flush=True)


if __name__ == "__main__":
    main()
