"""`lab replay --check FILE.rrd`: read a `lab replay` recording back without a viewer; what each robot did.

Per robot of the recording (``/series/<robot>/...``, lab/replay.py), from its foot-contact series c (N, 4),
legs FL, FR, RL, RR, at the policy rate:
- ``contact_fraction`` per leg (share of steps in contact) and ``touchdowns_per_s`` per leg (no contact ->
  contact transitions a second);
- the Pearson correlation of the contact signals of each pair group, averaged over its two pairs:
  ``diagonal`` (FL+RR, FR+RL), ``lateral`` (left-right: FL+FR, RL+RR), ``ipsilateral`` (front-hind of a side:
  FL+RL, FR+RR); +1 is in phase, -1 in antiphase;
- ``pattern``: "trot" when the diagonal pairs are in phase (>= 0.5) and the others not (<= 0), "pace" for
  the ipsilateral pairs, "bound" for the lateral ones, "pronk" when all three are >= 0.5, "standing" when a
  foot never lifts, else "mixed" (footfalls in no one of those phase relations);
- ``speed``: ``reports.command_tracking`` rows of the recorded command vs base velocity (after 1 s of each
  command), when the recording has base velocities (rollouts do).
These are descriptions of the footfalls, beside `lab walk-check`'s verdict (whose "trots" is the project's
criterion: every foot lifts, slip <= 0.15 m/s), not a second criterion.
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd

from reports import robot_log as RL
from reports.command_tracking import command_tracking
from trainers.errors import UserInputError
from trainers.robot.constants import LEGS

IN_PHASE, NOT_IN_PHASE = 0.5, 0.0  # correlation thresholds of ``pattern``
PAIRS = {"diagonal": (("FL", "RR"), ("FR", "RL")), "lateral": (("FL", "FR"), ("RL", "RR")),
         "ipsilateral": (("FL", "RL"), ("FR", "RR"))}
PATTERN_OF_GROUP = {"diagonal": "trot", "ipsilateral": "pace", "lateral": "bound"}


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
            steps = np.asarray(rb.column("sim_time").cast(pa.int64()).to_pylist(), dtype=np.int64) * 1e-9
            values = np.array([v[0] for v in rb.column("Scalars:scalars").to_pylist()], dtype=float)
            parts.setdefault(robot, {}).setdefault(rest, []).append((steps, values))
    except (OSError, ValueError, RuntimeError) as exc:
        raise UserInputError(f"--check {path!r}: not a readable Rerun recording ({exc})") from None
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    for robot, series in parts.items():
        out[robot] = {}
        for name, chunks in series.items():
            steps, values = np.concatenate([c[0] for c in chunks]), np.concatenate([c[1] for c in chunks])
            order = np.argsort(steps, kind="stable")
            out[robot][name] = (steps[order], values[order])
    return out


def contact_pattern(contacts: np.ndarray, rate_hz: float) -> dict:
    """The module doc's figures of one robot's contacts (N, 4) bool, legs in LEGS order, at ``rate_hz``."""
    c = np.asarray(contacts, dtype=bool)
    leg = {name: i for i, name in enumerate(LEGS)}
    touchdowns = (~c[:-1] & c[1:]).sum(0) / (len(c) / rate_hz)
    lifts = bool((~c).any(0).all() and c.any(0).all())  # every foot both on and off the ground at times
    x = c.astype(float)
    corr = {}
    for group, pairs in PAIRS.items():
        corr[group] = (float(np.mean([np.corrcoef(x[:, leg[a]], x[:, leg[b]])[0, 1] for a, b in pairs]))
                       if lifts else float("nan"))
    if not lifts:
        pattern = "standing"
    elif min(corr.values()) >= IN_PHASE:
        pattern = "pronk"
    else:
        pattern = next((PATTERN_OF_GROUP[g] for g in PATTERN_OF_GROUP if corr[g] >= IN_PHASE
                        and all(v <= NOT_IN_PHASE for k, v in corr.items() if k != g)), "mixed")
    return {"contact_fraction": {name: float(c[:, i].mean()) for name, i in leg.items()},
            "touchdowns_per_s": {name: float(touchdowns[i]) for name, i in leg.items()},
            **corr, "pattern": pattern}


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
            frame = pd.DataFrame({"time": series["command/vx"][0],
                                  **{c: series[f"command/{a}"][1] for c, a in zip(RL.COMMAND_COLUMNS[:2], ("vx", "vy"))},
                                  **{c: series[f"base_velocity/{a}"][1]
                                     for c, a in zip(RL.BASE_VELOCITY_COLUMNS[:2], ("vx", "vy"))}})
            meta = RL.LogMeta(configuration=robot, run_id=robot, source="sim", rate_hz=rate)
            row["speed"] = command_tracking(RL.RobotLog(meta, frame))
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
