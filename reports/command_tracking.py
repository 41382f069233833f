"""Speed tracking of a robot log under piecewise-constant commands (the paper's 0.6 / -0.6 m/s protocol).

For every commanded planar velocity (cmd_vx, cmd_vy), over the steps at least ``settle_s`` after that
command began (a command segment starts where the command changes):
  base_vx = mean of the logged base-frame vx,  abs_vy = mean |base vy - cmd vy|,  error = base_vx - cmd_vx,
  drift_vy = mean (base vy - cmd vy)  (signed: abs_vy counts a trot's lateral sway as well, drift_vy only
  the net sideways motion; information beside the criterion, not part of it).
The walking criterion of the project (issue "Teachers that walk"): |error| <= 0.1 m/s for every command
and abs_vy <= 0.1 m/s.
"""

from __future__ import annotations

import numpy as np

from reports.robot_log import BASE_VELOCITY_COLUMNS, COMMAND_COLUMNS, RobotLog
from trainers.errors import UserInputError

SETTLE_S = 1.0
MAX_SPEED_ERROR = 0.1  # m/s
MAX_LATERAL = 0.1  # m/s


def command_tracking(log: RobotLog, settle_s: float = SETTLE_S) -> list[dict[str, float]]:
    """One row per distinct planar command: cmd_vx, cmd_vy, base_vx, abs_vy, drift_vy, error, steps (module doc)."""
    frame = log.frame
    if not set(BASE_VELOCITY_COLUMNS[:2]) <= set(frame.columns):
        raise UserInputError("the log has no base velocity columns (base_vx, base_vy); speed tracking needs them")
    return command_tracking_arrays(frame["time"].to_numpy(), frame[list(COMMAND_COLUMNS[:2])].to_numpy(),
                                   frame[list(BASE_VELOCITY_COLUMNS[:2])].to_numpy(), settle_s)


def _settled(t: np.ndarray, cmd: np.ndarray, settle_s: float) -> np.ndarray:
    """The steps at least ``settle_s`` after their command segment began (a segment starts where cmd changes)."""
    changed = np.r_[True, (np.diff(cmd, axis=0) != 0).any(1)]
    segment_start = t[np.maximum.accumulate(np.where(changed, np.arange(len(t)), 0))]
    return t - segment_start >= settle_s - 1e-9


def command_tracking_arrays(t: np.ndarray, cmd: np.ndarray, v: np.ndarray,
                            settle_s: float = SETTLE_S) -> list[dict[str, float]]:
    """``command_tracking`` of arrays: time t (T,) [s], planar command cmd (T, 2) and base-frame velocity
    v (T, 2) [m/s]."""
    settled = _settled(t, cmd, settle_s)
    rows = []
    for c in np.unique(cmd[settled], axis=0):
        sel = settled & (cmd == c).all(1)
        base_vx, lateral = float(v[sel, 0].mean()), v[sel, 1] - c[1]
        rows.append({"cmd_vx": float(c[0]), "cmd_vy": float(c[1]), "base_vx": base_vx,
                     "abs_vy": float(np.abs(lateral).mean()), "drift_vy": float(lateral.mean()),
                     "error": base_vx - float(c[0]), "steps": int(sel.sum())})
    return rows


def tracking_error_rms(log: RobotLog, settle_s: float = SETTLE_S) -> float:
    """The planar speed error [m/s], sqrt(mean_t ((vx - cmd_vx)^2 + (vy - cmd_vy)^2)) over the steps at least
    ``settle_s`` after each command began: a coefficient map's tracking objective (lab/sweep/map_design.py)."""
    frame = log.frame
    t, cmd = frame["time"].to_numpy(), frame[list(COMMAND_COLUMNS[:2])].to_numpy()
    v = frame[list(BASE_VELOCITY_COLUMNS[:2])].to_numpy()
    settled = _settled(t, cmd, settle_s)
    if not settled.any():
        raise UserInputError(f"the log is shorter than the {settle_s:g} s a command settles; no speed to compare")
    return float(np.sqrt(np.mean(np.sum((v[settled] - cmd[settled]) ** 2, axis=1))))


def tracks_commands(rows: list[dict[str, float]]) -> bool:
    """Every command's |error| <= 0.1 m/s and mean |vy - cmd vy| <= 0.1 m/s."""
    return bool(rows) and all(abs(r["error"]) <= MAX_SPEED_ERROR and r["abs_vy"] <= MAX_LATERAL for r in rows)


def log_walks(log: RobotLog) -> tuple[bool, int]:
    """(walks on this log, its falls): every command tracked (``tracks_commands``) and no fall. One log's
    verdict; the whole one (trot, falls over many robots) is `lab walk-check`'s."""
    falls = int(log.frame.attrs.get("falls", 0))
    return tracks_commands(command_tracking(log)) and falls == 0, falls


def describe(rows: list[dict[str, float]]) -> str:
    """One line: 'cmd +0.60: vx +0.55 (err -0.05), |vy| 0.04 (drift +0.01); ...; tracks: yes'."""
    parts = [f"cmd {r['cmd_vx']:+.2f}: vx {r['base_vx']:+.2f} (err {r['error']:+.2f}), |vy| {r['abs_vy']:.2f} "
             f"(drift {r['drift_vy']:+.2f})" for r in rows]
    return "; ".join(parts) + f"; tracks: {'yes' if tracks_commands(rows) else 'no'}"
