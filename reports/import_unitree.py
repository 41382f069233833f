"""Convert a real GO2 log recorded from the Unitree SDK's low-level state into the robot-log schema.

Default column mapping ``unitree`` (override any entry with ``--map KEY=COLUMN``):
- ``time`` <- ``timestamp``, in ``time_unit`` s (``s``, ``ms``, ``us`` or ``ns``);
- per motor index i of the SDK (LowState.motor_state[i], LowCmd.motor_cmd[i]):
  ``q`` <- ``q_{i}``, ``dq`` <- ``dq_{i}``, ``tau`` <- ``tau_est_{i}``, ``q_des`` <- ``q_cmd_{i}``;
- commands: ``cmd_vx`` <- ``vx_cmd``, ``cmd_vy`` <- ``vy_cmd``, ``cmd_wz`` <- ``wz_cmd``.
The SDK orders motors FR, FL, RR, RL x (hip, thigh, calf): index 0 is FR_hip, 3 is FL_hip, 6 RR_hip,
9 RL_hip. They are mapped by name onto the project's order FL, FR, RL, RR. The rate is the log's
median time step; it must be fixed.
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd

from reports import robot_log as RL
from trainers.errors import UserInputError
from trainers.robot import constants as C

SDK_LEG_ORDER = ("FR", "FL", "RR", "RL")
SDK_INDEX = {f"{leg}_{part}_joint": 3 * SDK_LEG_ORDER.index(leg) + k for leg in SDK_LEG_ORDER
             for k, part in enumerate(C.PARTS)}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
MAX_LOG_BYTES = 512 * 2 ** 20  # 512 MiB on disk: ~1 h of a 500 Hz SDK log as CSV; larger ones are refused

UNITREE_MAPPING = {"time": "timestamp", "time_unit": "s", "q": "q_{i}", "dq": "dq_{i}", "tau": "tau_est_{i}",
                   "q_des": "q_cmd_{i}", "cmd_vx": "vx_cmd", "cmd_vy": "vy_cmd", "cmd_wz": "wz_cmd"}
MAPPINGS = {"unitree": UNITREE_MAPPING}


def resolve_mapping(name: str, overrides: list[str] = ()) -> dict[str, str]:
    if name not in MAPPINGS:
        raise UserInputError(f"unknown mapping {name!r}; known: {', '.join(MAPPINGS)}")
    mapping = dict(MAPPINGS[name])
    for item in overrides:
        key, _, value = item.partition("=")
        if key not in mapping or not value:
            raise UserInputError(f"--map {item!r}: use KEY=COLUMN with KEY one of {', '.join(mapping)}")
        mapping[key] = value
    if mapping["time_unit"] not in TIME_UNITS:
        raise UserInputError(f"time_unit must be one of {', '.join(TIME_UNITS)}, got {mapping['time_unit']!r}")
    return mapping


def import_unitree(path: str, configuration: str, mapping: dict[str, str], run_id: str = "",
                   policy: str = "student") -> RL.RobotLog:
    """Read a Unitree-style CSV/Parquet log of the ``policy`` on the robot and return it in the robot-log schema
    (validated)."""
    if os.path.isdir(path):
        raise UserInputError(f"log {path!r} is a folder; give one log file (.csv or .parquet)")
    if not os.path.isfile(path):
        raise UserInputError(f"log {path!r} does not exist")
    size = os.path.getsize(path)
    if size > MAX_LOG_BYTES:
        raise UserInputError(f"log {path!r} is {size / 2 ** 20:.0f} MiB, over the {MAX_LOG_BYTES // 2 ** 20} MiB "
                             f"this importer reads into memory; split it into shorter logs")
    try:
        src = pd.read_parquet(path) if path.endswith(".parquet") else pd.read_csv(path)
    except Exception as exc:  # noqa: BLE001 - parse errors vary
        raise UserInputError(f"log {path!r} could not be read: {type(exc).__name__}") from None
    wanted = {"time": mapping["time"]}
    for field in RL.JOINT_FIELDS:
        for joint in C.JOINT_NAMES:
            wanted[f"{field}_{joint}"] = mapping[field].format(i=SDK_INDEX[joint])
    for c in RL.COMMAND_COLUMNS:
        wanted[c] = mapping[c]
    missing = [v for v in wanted.values() if v not in src.columns]
    if missing:
        more = f" (+{len(missing) - 3} more)" if len(missing) > 3 else ""
        raise UserInputError(f"log {path!r} lacks columns {', '.join(missing[:3])}{more}; "
                             "adjust the mapping with --map KEY=COLUMN (see reports/import_unitree.py)")
    if len(src) < 2:
        raise UserInputError(f"log {path!r} has {len(src)} data row(s); a log needs at least 2")
    columns = {}
    for ours, theirs in wanted.items():
        values = pd.to_numeric(src[theirs], errors="coerce")
        text = values.isna() & src[theirs].notna()  # empty cells stay NaN (RL.validate names those)
        if text.any():
            row = int(np.argmax(text.to_numpy()))
            raise UserInputError(f"log {path!r}: column {theirs!r} holds a non-number at data row {row + 1} "
                                 f"({src[theirs].iloc[row]!r}); fix or drop that row")
        columns[ours] = values.to_numpy(dtype=float)
    frame = pd.DataFrame(columns)
    frame["time"] = (frame["time"] - frame["time"].iloc[0]) * TIME_UNITS[mapping["time_unit"]]
    dt = np.diff(frame["time"].to_numpy())
    if len(dt) == 0 or (dt <= 0).any():
        bad = int(np.argmax(dt <= 0)) + 1 if len(dt) else 0
        raise UserInputError(f"log {path!r}: time is not increasing at data row {bad + 1}")
    meta = RL.LogMeta(configuration=configuration, run_id=run_id, source="real", rate_hz=float(1.0 / np.median(dt)),
                      policy=policy)
    RL.validate(frame, meta, repr(path))
    return RL.RobotLog(meta, frame)
