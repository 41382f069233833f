"""Robot logs: one row per policy step at a fixed rate, from simulation or a real GO2 (schema idh-robot-log/1).

Columns (joint order FL, FR, RL, RR x hip, thigh, calf, names from ``trainers.robot.constants``):
- ``time`` [s], strictly increasing, fixed step 1 / rate;
- ``q_<joint>`` [rad], ``dq_<joint>`` [rad/s], ``q_des_<joint>`` [rad] (position targets),
  ``tau_<joint>`` [N m] (measured or estimated joint torque);
- ``cmd_vx``, ``cmd_vy`` [m/s], ``cmd_wz`` [rad/s];
- optional ``base_vx``, ``base_vy``, ``base_vz`` [m/s] (base frame).
Metadata: ``configuration`` (baseline | no_aux | with_aux | any name), ``run_id``, ``source`` (sim | real),
``rate_hz``, ``policy`` (teacher | student: which policy drove the robot; empty where unknown, e.g. a log
written before the field existed or a real robot's converted without it). Parquet keeps it in the file's
key-value metadata; a CSV carries it as a first line ``# {json}``.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from trainers.atomic import atomic_path
from trainers.errors import UserInputError
from trainers.robot import constants as C

SCHEMA = "idh-robot-log/1"
POLICIES = ("teacher", "student", "")  # LogMeta.policy; "" = not recorded
JOINT_FIELDS = ("q", "dq", "q_des", "tau")
COMMAND_COLUMNS = ("cmd_vx", "cmd_vy", "cmd_wz")
BASE_VELOCITY_COLUMNS = ("base_vx", "base_vy", "base_vz")


def joint_columns(field: str) -> list[str]:
    return [f"{field}_{j}" for j in C.JOINT_NAMES]


REQUIRED = ["time"] + [c for f in JOINT_FIELDS for c in joint_columns(f)] + list(COMMAND_COLUMNS)


@dataclass
class LogMeta:
    configuration: str
    run_id: str = ""
    source: str = "sim"  # sim | real
    rate_hz: float = 50.0
    policy: str = ""  # POLICIES: the teacher (privileged observations) or the deployed student


@dataclass
class RobotLog:
    meta: LogMeta
    frame: pd.DataFrame

    def joints(self, field: str) -> np.ndarray:
        """(N, 12) array of one joint field."""
        return self.frame[joint_columns(field)].to_numpy(dtype=float)

    @property
    def dt(self) -> float:
        return 1.0 / self.meta.rate_hz


def validate(frame: pd.DataFrame, meta: LogMeta, name: str) -> None:
    """One-line UserInputError for missing columns, NaNs, non-monotonic time, a rate that is not fixed."""
    missing = [c for c in REQUIRED if c not in frame.columns]
    if missing:
        more = f" (+{len(missing) - 3} more)" if len(missing) > 3 else ""
        raise UserInputError(f"robot log {name}: missing columns {', '.join(missing[:3])}{more} "
                             f"(schema {SCHEMA}, see reports/robot_log.py)")
    if meta.source not in ("sim", "real"):
        raise UserInputError(f"robot log {name}: source must be sim or real, got {meta.source!r}")
    if meta.policy not in POLICIES:
        raise UserInputError(f"robot log {name}: policy must be teacher, student or empty, got {meta.policy!r}")
    if not meta.rate_hz or meta.rate_hz <= 0:
        raise UserInputError(f"robot log {name}: rate_hz must be > 0")
    cols = REQUIRED + [c for c in BASE_VELOCITY_COLUMNS if c in frame.columns]
    values = frame[cols].to_numpy(dtype=float)
    if not np.isfinite(values).all():
        row, col = np.argwhere(~np.isfinite(values))[0]
        raise UserInputError(f"robot log {name}: NaN/inf in column {cols[col]} at data row {row + 1}")
    measured = [i for i, c in enumerate(cols) if c != "time"]  # stored as float32 (``stored_frame``)
    over = np.abs(values[:, measured]) > np.finfo(np.float32).max
    if over.any():
        row, col = np.argwhere(over)[0]
        raise UserInputError(f"robot log {name}: {values[row, measured[col]]:g} in column {cols[measured[col]]} at "
                             f"data row {row + 1} overflows the log's float32 (|x| <= 3.4e38); check the unit "
                             f"or the column mapping")
    t = frame["time"].to_numpy(dtype=float)
    dt = np.diff(t)
    if len(t) < 3:
        raise UserInputError(f"robot log {name}: needs at least 3 rows, has {len(t)}")
    if (dt <= 0).any():
        raise UserInputError(f"robot log {name}: time is not increasing at data row {int(np.argmax(dt <= 0)) + 2}")
    expected = 1.0 / meta.rate_hz
    if np.abs(dt - expected).max() > 0.05 * expected:
        raise UserInputError(f"robot log {name}: time steps {dt.min():.4f}-{dt.max():.4f} s do not match the "
                             f"fixed rate {meta.rate_hz:g} Hz")


def stored_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` as a log file holds it: every measurement column float32, ``time`` float64.

    float32 is what the GO2 reports (the Unitree SDK's LowState: q, dq, tau_est are float32), so a simulated
    log carries no more digits than a real one; it holds q to ~1e-7 rad, far below any metric's 3 decimals.
    ``time`` stays float64 (float32 steps of 0.02 s drift by ~1e-5 s at 200 s)."""
    return frame.astype({c: np.float32 for c in frame.columns if c != "time"})


def write(log: RobotLog, path: str, compression: str = "zstd") -> None:
    """Write .parquet (``compression``: pyarrow's codec name) or .csv atomically, as ``stored_frame``.

    Parquet float columns use BYTE_STREAM_SPLIT (each value's bytes regrouped by significance before the
    codec): a 10,000-step float32 log under zstd is 1.68 MB against 2.78 MB plain (BENCHMARKS.md, "Results
    export")."""
    validate(log.frame, log.meta, path)
    if not path.endswith((".parquet", ".csv")):
        raise UserInputError(f"robot log {path!r}: use a .parquet or .csv file name")
    meta = {"schema": SCHEMA, **asdict(log.meta)}
    frame = stored_frame(log.frame)
    with atomic_path(path) as tmp:
        if path.endswith(".parquet"):
            table = pa.Table.from_pandas(frame, preserve_index=False)
            table = table.replace_schema_metadata({**(table.schema.metadata or {}), b"idh": json.dumps(meta).encode()})
            floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
            pq.write_table(table, tmp, compression=compression, use_byte_stream_split=floats,
                           use_dictionary=[f.name for f in table.schema if f.name not in floats])
        else:
            with open(tmp, "w") as f:
                f.write("# " + json.dumps(meta) + "\n")
                frame.to_csv(f, index=False)


def _log_meta(meta: dict | None, path: str) -> LogMeta:
    """A log's metadata dict (None: the file had none) as LogMeta; one line naming what is missing."""
    if meta is None:
        raise UserInputError(f"robot log {path!r} has no metadata (configuration, source, rate_hz); "
                             "write it with `lab eval` or convert it with `lab import-log`")
    try:
        return LogMeta(configuration=str(meta["configuration"]), run_id=str(meta.get("run_id", "")),
                       source=str(meta.get("source", "sim")), rate_hz=float(meta["rate_hz"]),
                       policy=str(meta.get("policy", "")))
    except (KeyError, TypeError, ValueError, AttributeError):
        raise UserInputError(f"robot log {path!r}: metadata needs configuration and rate_hz") from None


def _csv_meta(path: str) -> dict | None:
    with open(path) as f:
        first = f.readline()
    return json.loads(first[1:]) if first.startswith("#") else None


def _read_file(path: str, frame: bool):
    """(metadata dict or None, the frame or None) of a .parquet or .csv log; the frame only when asked."""
    if not os.path.isfile(path):
        raise UserInputError(f"robot log {path!r} does not exist")
    try:
        if path.endswith(".parquet"):
            if not frame:
                raw = (pq.read_schema(path).metadata or {}).get(b"idh")
                return (json.loads(raw) if raw else None), None
            table = pq.read_table(path)
            raw = (table.schema.metadata or {}).get(b"idh")
            return (json.loads(raw) if raw else None), table.to_pandas()
        if path.endswith(".csv"):
            meta = _csv_meta(path)
            return meta, (pd.read_csv(path, skiprows=1 if meta is not None else 0) if frame else None)
        raise UserInputError(f"robot log {path!r}: use a .parquet or .csv file")
    except UserInputError:
        raise
    except Exception as exc:  # noqa: BLE001 - pyarrow/pandas parse errors vary
        raise UserInputError(f"robot log {path!r} could not be read: {type(exc).__name__}") from None


def read_meta(path: str) -> LogMeta:
    """A robot log's metadata alone (its Parquet schema or CSV header line; the samples are not read or
    validated): which run and configuration drove it, for finding a run's logs among many."""
    return _log_meta(_read_file(path, frame=False)[0], path)


def read(path: str) -> RobotLog:
    """Read and validate a robot log written by ``write`` (or by hand in the same schema)."""
    meta, frame = _read_file(path, frame=True)
    log_meta = _log_meta(meta, path)
    frame = frame.astype({c: np.float64 for c in frame.columns if pd.api.types.is_float_dtype(frame[c])})
    validate(frame, log_meta, repr(path))
    return RobotLog(log_meta, frame)  # float64 in memory (the metrics' sums), whatever the file stored
