"""`lab replay --check FILE.rrd`: read a `lab replay` recording back without a viewer; what each robot did.

Per robot of the recording (``/series/<robot>/...``, lab/replay/recording.py), from its foot-contact series c (N, 4),
legs FL, FR, RL, RR, at the policy rate:
- ``contact_fraction`` per leg (share of steps in contact) and ``touchdowns_per_s`` per leg (no contact ->
  contact transitions a second);
- the contact correlation of each pair group (``diagonal``, ``lateral``, ``ipsilateral``) and the footfall
  ``pattern`` they make (trot, pace, bound, pronk, standing when a foot never lifts or never touches, mixed):
  trainers/eval/gait.py, the same figures the gait meter gives over many robots;
- ``speed``: ``reports.command_tracking`` rows of the recorded command vs base velocity (after 1 s of each
  command), when the recording has base velocities (rollouts do).
These are descriptions of the footfalls, beside `lab walk-check`'s verdict (whose "trots" is the project's
criterion: every foot lifts, slip <= 0.15 m/s), not a second criterion.
"""

from __future__ import annotations

import os

import numpy as np

from reports.command_tracking import command_tracking_arrays
from trainers.errors import UserInputError
from trainers.eval.gait import contact_sums, footfall_pattern, pair_correlations
from trainers.robot.constants import LEGS


def read_series(path: str) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """robot -> series path below ``/series/<robot>/`` -> (sim_time [s] (N,), value (N,)), sorted by time."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    if not os.path.isfile(path):
        raise UserInputError(f"--check {path!r}: no such file; give a .rrd written by `lab replay --save`")
    parts: dict[str, dict[str, list]] = {}
    try:
        for ch in RrdReader(path).stream():
            entity = str(ch.entity_path)
            if not entity.startswith("/series/"):
                continue
            rb = ch.to_record_batch()
            if "sim_time" not in rb.schema.names or "Scalars:scalars" not in rb.schema.names:
                continue
            robot, _, rest = entity[len("/series/"):].partition("/")
            times = np.asarray(rb.column("sim_time").cast(pa.int64()).to_pylist(), dtype=np.int64) * 1e-9
            values = np.array([v[0] for v in rb.column("Scalars:scalars").to_pylist()], dtype=float)
            parts.setdefault(robot, {}).setdefault(rest, []).append((times, values))
    except (OSError, ValueError, RuntimeError) as exc:
        raise UserInputError(f"--check {path!r}: not a readable Rerun recording ({exc})") from None
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    for robot, series in parts.items():
        out[robot] = {}
        for name, chunks in series.items():
            times, values = np.concatenate([c[0] for c in chunks]), np.concatenate([c[1] for c in chunks])
            order = np.argsort(times, kind="stable")
            out[robot][name] = (times[order], values[order])
    return out


def contact_pattern(contacts: np.ndarray, rate_hz: float) -> dict:
    """The module doc's figures of one robot's contacts (N, 4) bool, legs in LEGS order, at ``rate_hz``."""
    c = np.asarray(contacts, dtype=bool)
    touchdowns = (~c[:-1] & c[1:]).sum(0) / (len(c) / rate_hz)
    corr = pair_correlations(*contact_sums(c))
    steps_each_foot = bool(c.any(0).all() and (~c).any(0).all())  # every foot both touches and lifts
    return {"contact_fraction": {leg: float(c[:, i].mean()) for i, leg in enumerate(LEGS)},
            "touchdowns_per_s": {leg: float(touchdowns[i]) for i, leg in enumerate(LEGS)},
            **corr, "pattern": footfall_pattern(corr) if steps_each_foot else "standing"}


def check_recording(path: str) -> list[dict]:
    """One row per robot of the recording: its name, steps, ``contact_pattern`` and ``speed``."""
    rows = []
    for robot, series in sorted(read_series(path).items()):
        if not all(f"contact/{leg}" in series for leg in LEGS):
            raise UserInputError(f"--check {path!r}: robot {robot!r} has no foot-contact series; record it with "
                                 f"`lab replay --run RUN_ID --save FILE.rrd`")
        time, _ = series[f"contact/{LEGS[0]}"]
        contacts = np.stack([series[f"contact/{leg}"][1] > 0.5 for leg in LEGS], 1)
        if len(time) < 2:
            raise UserInputError(f"--check {path!r}: robot {robot!r} has fewer than 2 steps")
        rate = 1.0 / float(np.median(np.diff(time)))  # the policy rate of the recording's sim_time timeline
        row = {"robot": robot, "steps": int(len(time)), "rate_hz": round(rate, 3), **contact_pattern(contacts, rate)}
        if all(k in series for k in ("command/vx", "command/vy", "base_velocity/vx", "base_velocity/vy")):
            cmd = np.stack([series[f"command/{a}"][1] for a in ("vx", "vy")], 1)
            vel = np.stack([series[f"base_velocity/{a}"][1] for a in ("vx", "vy")], 1)
            row["speed"] = command_tracking_arrays(series["command/vx"][0], cmd, vel)
        rows.append(row)
    if not rows:
        raise UserInputError(f"--check {path!r}: no robot series in the recording (is it from `lab replay`?)")
    return rows


def describe(row: dict) -> str:
    """One line per robot."""
    cf = "/".join(f"{row['contact_fraction'][leg]:.2f}" for leg in LEGS)
    td = "/".join(f"{row['touchdowns_per_s'][leg]:.1f}" for leg in LEGS)
    speed = ""
    if row.get("speed"):
        speed = "  vx " + ", ".join(f"{r['cmd_vx']:+.1f}->{r['base_vx']:+.2f}" for r in row["speed"])
    return (f"{row['robot']}: {row['steps']} steps  contact {cf}  touchdowns/s {td}  contact correlation: diagonal "
            f"{row['diagonal']:+.2f}, lateral {row['lateral']:+.2f}, ipsilateral {row['ipsilateral']:+.2f}  "
            f"pattern: {row['pattern']}{speed}")
