"""MuJoCo Warp on warp's CPU device against MuJoCo C, on this project's GO2 scene (issue 14's first fact).

    pip install '.[gpu]'        # mujoco-warp and warp-lang (not part of the CPU install)
    python benchmarks/warp_cpu_parity.py [--worlds 8] [--steps 400] [--seed 0]

Both engines start every world from the default pose 2 cm above the flat ground and apply the same joint
torques each physics step: a PD pull toward the default pose plus noise,
tau = 20 (q0 - q) - 0.5 dq + N(0, 3^2) N m, computed from each engine's own state (so the two runs
differ only by the engines). Prints one JSON line: warp's first-step compile time, its per-step time
for all worlds, and the largest joint-angle and base-position differences at steps 10, 100 and the last.
Warp runs float32, MuJoCo C float64: the differences are the engines' rounding and solver paths grown by
contact dynamics, not a model mismatch (a model mismatch shows at step 1).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import mujoco
import numpy as np

from trainers.env.config import EnvConfig
from trainers.env.scene import compile_scene
from trainers.env.terrain import Terrain

KP, KD, NOISE = 20.0, 0.5, 3.0  # N m / rad, N m s / rad, N m
REPORT_AT = (1, 10, 100)


def torques(q: np.ndarray, dq: np.ndarray, q0: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """tau = KP (q0 - q) - KD dq + noise, (worlds, 12)."""
    return KP * (q0 - q) - KD * dq + noise


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worlds", type=int, default=8)
    p.add_argument("--steps", type=int, default=400, help="physics steps (4 per policy step)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    if args.worlds < 1 or args.steps < 1:
        print("error: --worlds and --steps must be >= 1", file=sys.stderr)
        return 2
    try:
        import mujoco_warp as mjw
        import warp as wp
    except ImportError as e:
        print(f"error: {e.name} is not installed; install the GPU extra: pip install '.[gpu]'", file=sys.stderr)
        return 1

    cfg = EnvConfig()
    scene = compile_scene(None, cfg.sim, Terrain.generate(cfg.terrain))
    m, ix = scene.model, scene.index
    start = mujoco.MjData(m)
    start.qpos[:] = m.qpos0
    start.qpos[ix.joint_qpos] = scene.default_q
    start.qpos[2] = scene.stand_height + 0.02
    mujoco.mj_forward(m, start)
    noise = np.random.default_rng(args.seed).normal(0.0, NOISE, (args.steps, args.worlds, m.nu))
    report = sorted({s for s in REPORT_AT if s < args.steps} | {args.steps})

    # MuJoCo C, world by world
    ref = {s: np.empty((args.worlds, m.nq)) for s in report}
    for w in range(args.worlds):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = start.qpos, 0.0
        for k in range(args.steps):
            d.ctrl[:] = torques(d.qpos[ix.joint_qpos], d.qvel[ix.joint_dof], scene.default_q, noise[k, w])
            mujoco.mj_step(m, d)
            if k + 1 in ref:
                ref[k + 1][w] = d.qpos

    # MuJoCo Warp, all worlds at once on the CPU device
    out = {"worlds": args.worlds, "steps": args.steps, "warp": wp.__version__, "mujoco_warp": mjw.__version__}
    with wp.ScopedDevice("cpu"):
        mw = mjw.put_model(m)
        dw = mjw.put_data(m, start, nworld=args.worlds, nconmax=32, njmax=128)
        jq, jv = np.asarray(ix.joint_qpos), np.asarray(ix.joint_dof)
        t0, t_first = time.perf_counter(), None
        for k in range(args.steps):
            q, dq = dw.qpos.numpy()[:, jq], dw.qvel.numpy()[:, jv]
            dw.ctrl.assign(torques(q, dq, scene.default_q, noise[k]).astype(np.float32))
            mjw.step(mw, dw)
            if k == 0:
                wp.synchronize()
                t_first = time.perf_counter() - t0
                t0 = time.perf_counter()
            if k + 1 in ref:
                qw = dw.qpos.numpy()
                c = ref[k + 1]
                out[f"step_{k + 1}"] = {"max_joint_diff_rad": float(np.abs(qw[:, jq] - c[:, jq]).max()),
                                        "max_base_pos_diff_m": float(np.abs(qw[:, :3] - c[:, :3]).max())}
        wp.synchronize()
    out["first_step_s"] = round(t_first, 2)  # kernel compilation (cached for later runs)
    if args.steps > 1:
        out["step_s_all_worlds"] = round((time.perf_counter() - t0) / (args.steps - 1), 4)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
