"""Actuator logs: per-joint target, position, velocity and torque at a fixed rate (CSV or Parquet).

Columns: ``time`` [s], optional ``segment`` (int; rows of one segment are one continuous recording,
history never crosses segments), and for each joint J of ``constants.JOINT_NAMES`` (FL_hip_joint ...):
``J_q_des`` (position target, rad), ``J_q`` (rad), ``J_dq`` (rad/s), ``J_tau`` (N m). These are the
fields a real GO2 gives through the Unitree SDK: LowCmd motor_cmd[i].q and LowState motor_state[i].q,
.dq, .tau_est.
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd

from trainers.atomic import atomic_path
from trainers.errors import UserInputError
from trainers.robot import constants as C

FIELDS = ("q_des", "q", "dq", "tau")


def column(joint: str, field: str) -> str:
    """Column name of one joint's field."""
    return f"{joint}_{field}"


def required_columns() -> list[str]:
    return ["time"] + [column(j, f) for j in C.JOINT_NAMES for f in FIELDS]


def write_log(df: pd.DataFrame, path: str) -> None:
    """Write CSV or Parquet by extension, atomically."""
    if not path.endswith((".parquet", ".csv")):
        raise UserInputError(f"actuator log {path!r}: use a .parquet or .csv file name")
    with atomic_path(path) as tmp:
        if path.endswith(".parquet"):
            df.to_parquet(tmp, index=False)
        else:
            df.to_csv(tmp, index=False)


def read_log(path: str) -> tuple[pd.DataFrame, float]:
    """Read and validate a log; return it (with a ``segment`` column) and its rate [Hz].

    Raises UserInputError with one line for a missing file, unknown format, missing columns, NaNs,
    non-monotonic time or an irregular rate.
    """
    if not os.path.isfile(path):
        raise UserInputError(f"actuator log {path!r} does not exist; make one with `lab actuator generate --out {path}`")
    try:
        if path.endswith(".parquet"):
            df = pd.read_parquet(path)
        elif path.endswith(".csv"):
            df = pd.read_csv(path)
        else:
            raise UserInputError(f"actuator log {path!r}: use a .parquet or .csv file")
    except UserInputError:
        raise
    except Exception as exc:
        raise UserInputError(f"actuator log {path!r} could not be read: {type(exc).__name__}") from None
    missing = [c for c in required_columns() if c not in df.columns]
    if missing:
        more = f" (+{len(missing) - 3} more)" if len(missing) > 3 else ""
        raise UserInputError(f"actuator log {path!r} lacks columns {', '.join(missing[:3])}{more}; "
                         "expected time and J_q_des, J_q, J_dq, J_tau per joint")
    if "segment" not in df.columns:
        df = df.assign(segment=0)
    values = df[required_columns()].to_numpy(dtype=float)
    if not np.isfinite(values).all():
        row = int(np.where(~np.isfinite(values).all(axis=1))[0][0])
        raise UserInputError(f"actuator log {path!r} has NaN/inf values (first at row {row}); drop or repair those rows")
    dts = []
    for _, seg in df.groupby("segment", sort=False):
        dt = np.diff(seg["time"].to_numpy())
        if len(dt) and (dt <= 0).any():
            raise UserInputError(f"actuator log {path!r}: time is not increasing within segment {seg['segment'].iloc[0]}")
        dts.append(dt)
    dt = np.concatenate(dts) if dts else np.array([])
    if len(dt) == 0:
        raise UserInputError(f"actuator log {path!r} has fewer than 2 rows per segment")
    med = float(np.median(dt))
    if np.abs(dt - med).max() > 0.01 * med:
        raise UserInputError(f"actuator log {path!r}: rate is not fixed (steps {dt.min():.5f}..{dt.max():.5f} s)")
    return df, 1.0 / med
