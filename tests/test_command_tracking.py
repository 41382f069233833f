"""Speed tracking of a robot log under the protocol, on a log whose velocities are set by hand."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from reports import robot_log as RL
from reports.command_tracking import command_tracking, describe, log_walks, tracks_commands


def _log(vx_forward: float, vx_back: float, vy: float | np.ndarray) -> RL.RobotLog:
    """4 s at 50 Hz (vy a constant or (200,) per step): +0.6 for 2 s, then -0.6 for 2 s; the base reaches
    its speed 0.5 s after each switch and is at 0 before (so the first second of each command must not count)."""
    t = np.arange(200) * 0.02
    cmd_vx = np.where(t < 2.0, 0.6, -0.6)
    since = np.where(t < 2.0, t, t - 2.0)
    base_vx = np.where(since < 0.5, 0.0, np.where(t < 2.0, vx_forward, vx_back))
    data = {"time": t, "cmd_vx": cmd_vx, "cmd_vy": 0.0, "cmd_wz": 0.0, "base_vx": base_vx,
            "base_vy": vy, "base_vz": 0.0}
    for f in RL.JOINT_FIELDS:
        for col in RL.joint_columns(f):
            data[col] = 0.0
    return RL.RobotLog(RL.LogMeta(configuration="baseline", run_id="r", source="sim", rate_hz=50.0), pd.DataFrame(data))


def test_speed_after_one_second_of_each_command():
    rows = command_tracking(_log(0.65, -0.52, 0.05))
    by_cmd = {r["cmd_vx"]: r for r in rows}
    assert by_cmd[0.6]["base_vx"] == pytest.approx(0.65) and by_cmd[0.6]["error"] == pytest.approx(0.05)
    assert by_cmd[-0.6]["error"] == pytest.approx(0.08)  # -0.52 - (-0.6)
    assert by_cmd[0.6]["steps"] == 50 and by_cmd[-0.6]["steps"] == 50  # t - start >= 1 s of each 2-s segment
    assert by_cmd[0.6]["abs_vy"] == pytest.approx(0.05)
    assert tracks_commands(rows) and describe(rows).endswith("tracks: yes")
    assert "cmd +0.60: vx +0.65 (err +0.05), |vy| 0.05 (drift +0.05)" in describe(rows)


@pytest.mark.parametrize("forward, back, vy", [(0.75, -0.6, 0.0), (0.6, -0.45, 0.0), (0.6, -0.6, 0.15)])
def test_too_fast_too_slow_or_drifting_does_not_track(forward, back, vy):
    assert not tracks_commands(command_tracking(_log(forward, back, vy)))


def test_lateral_sway_counts_in_abs_vy_and_only_the_net_motion_in_drift():
    # base vy alternating +0.15 / -0.07 m/s step by step: mean |vy| = (0.15 + 0.07) / 2 = 0.11 (over the 0.1
    # limit), mean vy = (0.15 - 0.07) / 2 = +0.04 (the net sideways motion)
    vy = np.where(np.arange(200) % 2 == 0, 0.15, -0.07)
    rows = command_tracking(_log(0.6, -0.6, vy))
    for r in rows:
        assert r["abs_vy"] == pytest.approx(0.11) and r["drift_vy"] == pytest.approx(0.04)
    assert not tracks_commands(rows)


def test_a_log_walks_when_it_tracks_and_never_falls():
    log = _log(0.62, -0.58, 0.03)
    assert log_walks(log) == (True, 0)
    log.frame.attrs["falls"] = 1  # one fall on an otherwise tracking log: does not walk
    assert log_walks(log) == (False, 1)
    assert log_walks(_log(0.6, -0.45, 0.0)) == (False, 0)  # slow backwards, no fall
