"""Robot-log schema and the nine real-robot metrics on small synthetic logs computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from reports import robot_log as RL
from reports.robot_metrics import compute, log_metrics
from trainers.errors import UserInputError
from trainers.robot import constants as C


def test_metrics_by_hand():
    dt = 0.5
    n = 4
    q = np.zeros((n, 12))
    q_des = np.zeros((n, 12))
    q_des[:, 0] = [0.0, 1.0, 1.0, 3.0]  # one joint moves
    dq = np.zeros((n, 12))
    dq[:, 1] = [1.0, -1.0, 2.0, 0.0]
    tau = np.zeros((n, 12))
    tau[:, 1] = [2.0, 2.0, -4.0, 0.0]
    m = compute(q, dq, q_des, tau, dt, torque_safe_frac=0.8, torque_rate_safe=10.0)
    # (q_des - q)^2: 0 + 1 + 1 + 9 = 11 over 48 entries
    assert m["position_error_rms"] == pytest.approx(np.sqrt(11 / 48))
    assert m["torque_mean"] == pytest.approx(8 / 48)
    # torque rate (only joint 1): 0, -12, 8 per dt -> squares 0, 144, 64 over 36 entries
    assert m["torque_rate_rms"] == pytest.approx(np.sqrt(208 / 36))
    # action rate: 2, 0, 4 -> 4 + 0 + 16 = 20 over 36
    assert m["action_rate_rms"] == pytest.approx(np.sqrt(20 / 36))
    # action acc: (1 - 2 + 0) / 0.25 = -4, (3 - 2 + 1) / 0.25 = 8 -> 16 + 64 = 80 over 24
    assert m["action_acc_rms"] == pytest.approx(np.sqrt(80 / 24))
    assert m["dof_vel_rms"] == pytest.approx(np.sqrt(6 / 48))
    # |tau dq| per step: 2, 2, 8, 0 -> mean 3; energy = 12 * 0.5 = 6
    assert m["mechanical_power"] == pytest.approx(3.0)
    assert m["energy"] == pytest.approx(6.0)
    # steps 1..3: rates 0, 12, 8 vs 10 -> step 2 unsafe; |tau| <= 0.8 * 23.7 everywhere -> 2 of 3 safe
    assert m["safe_occupancy"] == pytest.approx(100 * 2 / 3)
    tau[3, 2] = 0.81 * C.TORQUE_LIMIT["FL_calf_joint"]  # step 3 over the torque threshold too
    assert compute(q, dq, q_des, tau, dt, 0.8, 10.0)["safe_occupancy"] == pytest.approx(100 / 3)


def _frame(n=20, rate=50.0):
    rng = np.random.default_rng(0)
    data = {"time": np.arange(n) / rate}
    for f in RL.JOINT_FIELDS:
        for c in RL.joint_columns(f):
            data[c] = rng.normal(size=n)
    for c in RL.COMMAND_COLUMNS:
        data[c] = np.full(n, 0.6 if c == "cmd_vx" else 0.0)
    return pd.DataFrame(data)


@pytest.mark.parametrize("ext", ["parquet", "csv"])
def test_roundtrip_keeps_data_and_metadata(tmp_path, ext):
    log = RL.RobotLog(RL.LogMeta("with_aux", "abc", "real", 50.0), _frame())
    path = str(tmp_path / f"log.{ext}")
    RL.write(log, path)
    back = RL.read(path)
    assert back.meta == log.meta and RL.read_meta(path) == log.meta
    # stored as float32 (a relative rounding of at most 2^-24), plus for CSV the float32's shortest decimal
    # read back as float64 (at most 2^-24 more); time exact, and float64 in memory either way
    np.testing.assert_allclose(back.frame[RL.REQUIRED].to_numpy(), log.frame[RL.REQUIRED].to_numpy(), rtol=2 ** -23)
    np.testing.assert_array_equal(back.frame["time"], log.frame["time"])
    assert set(back.frame.dtypes) == {np.dtype("float64")}
    assert log_metrics(back) == pytest.approx(log_metrics(log), rel=1e-5)
    if ext == "parquet":
        import pyarrow.parquet as pq

        stored = {f.name: str(f.type) for f in pq.read_schema(path)}
        assert stored.pop("time") == "double" and set(stored.values()) == {"float"}


def test_bad_logs_one_line_each(tmp_path):
    meta = RL.LogMeta("baseline", rate_hz=50.0)
    good = _frame()
    cases = {
        "missing columns": good.drop(columns=["tau_FL_hip_joint"]),
        "NaN/inf in column q_FR_calf_joint": good.assign(q_FR_calf_joint=np.r_[np.nan, np.ones(19)]),
        "time is not increasing": good.assign(time=good["time"].to_numpy()[::-1]),
        "do not match the fixed rate": good.assign(time=np.arange(20) / 40.0),
    }
    for needle, frame in cases.items():
        with pytest.raises(UserInputError, match=needle) as err:
            RL.validate(frame, meta, "x")
        assert "\n" not in str(err.value)
    plain = tmp_path / "plain.csv"
    good.to_csv(plain, index=False)
    with pytest.raises(UserInputError, match="no metadata"):
        RL.read(str(plain))
    with pytest.raises(UserInputError, match="does not exist"):
        RL.read(str(tmp_path / "none.parquet"))
    with pytest.raises(UserInputError, match="no metadata"):
        RL.read_meta(str(plain))


def test_read_meta_reads_the_header_not_the_samples(tmp_path):
    """read_meta finds a log's run without reading its rows: a CSV whose header line is intact and whose rows
    are not samples gives its metadata there, and read's one-line error."""
    path = tmp_path / "rows_broken.csv"
    RL.write(RL.RobotLog(RL.LogMeta("no_aux", "run9", "sim", 50.0), _frame()), str(path))
    header = path.read_text().splitlines()[0]
    path.write_text(header + "\ntime,q\nnot,a number\n")
    assert RL.read_meta(str(path)) == RL.LogMeta("no_aux", "run9", "sim", 50.0)
    with pytest.raises(UserInputError, match="rows_broken.csv"):
        RL.read(str(path))


def test_failed_write_leaves_no_file_and_keeps_the_old_one(tmp_path):
    from trainers.atomic import atomic_path

    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(str(target)) as tmp:
            open(tmp, "w").write("half")
            raise RuntimeError("writer died")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_a_configurations_sample_is_its_policies_each_the_mean_of_its_logs():
    from types import SimpleNamespace

    from reports.real_robot import MeasuredLogs, real_robot_table
    from reports.robot_metrics import METRICS

    def log(run_id):
        return SimpleNamespace(meta=SimpleNamespace(run_id=run_id), frame=pd.DataFrame({"time": np.arange(10) * 0.02}))

    def metrics(v):
        return {m.key: v for m in METRICS}

    # baseline: policy "a" logged twice (1.0, 3.0) and policy "b" once (5.0); no_aux: one policy logged twice;
    # with_aux: two logs without a run id (a real robot's, converted without one): two policies
    logs = {"baseline": [log("a"), log("b"), log("a")], "no_aux": [log("c"), log("c")], "with_aux": [log(""), log("")]}
    values = {"baseline": [1.0, 5.0, 3.0], "no_aux": [2.0, 4.0], "with_aux": [6.0, 8.0]}
    measured = MeasuredLogs({c: [f"{c}{i}" for i in range(len(v))] for c, v in logs.items()}, logs,
                            {c: [metrics(v) for v in vs] for c, vs in values.items()}, 0.8, 300.0)
    cell = measured.cells()[0]
    assert cell.values == {"baseline": [2.0, 5.0], "no_aux": [3.0], "with_aux": [6.0, 8.0]}
    table, _ = real_robot_table(measured)
    assert table.rows[0].values[:2] == [3.5, 3.0]  # the mean of the policies, not of the 3 logs (3.0)
    assert math.isnan(table.rows[0].intervals[1][0])  # one policy: no interval, however many logs it has
    assert "Baseline: 2 policies, 3 logs, 30 steps; Dynamics w/o Aux: 1 policy, 2 logs, 20 steps" in table.caption
