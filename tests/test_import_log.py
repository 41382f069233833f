"""Import of a Unitree-style real-robot log: index mapping, units, bad input."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from reports import robot_log as RL
from reports.import_unitree import SDK_INDEX, import_unitree, resolve_mapping


def _unitree_csv(path, n=50, rate=50.0, unit_scale=1.0):
    t = 1000.0 + np.arange(n) / rate
    data = {"timestamp": t / unit_scale}
    for i in range(12):
        data[f"q_{i}"] = np.full(n, float(i))  # motor i holds angle i: shows where each motor lands
        data[f"dq_{i}"] = np.full(n, 0.1 * i)
        data[f"tau_est_{i}"] = np.full(n, -float(i))
        data[f"q_cmd_{i}"] = np.full(n, float(i) + 0.5)
    data.update(vx_cmd=np.full(n, 0.6), vy_cmd=np.zeros(n), wz_cmd=np.zeros(n))
    pd.DataFrame(data).to_csv(path, index=False)


def test_sdk_motor_order_is_mapped_by_name(tmp_path):
    src = tmp_path / "go2.csv"
    _unitree_csv(src)
    log = import_unitree(str(src), "with_aux", resolve_mapping("unitree"))
    assert SDK_INDEX["FR_hip_joint"] == 0 and SDK_INDEX["FL_hip_joint"] == 3 and SDK_INDEX["RL_calf_joint"] == 11
    q = log.joints("q")[0]
    # project order FL, FR, RL, RR: FL hip is SDK motor 3, FR hip motor 0, RL motors 9-11, RR motors 6-8
    assert q.tolist() == [3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8]
    assert log.joints("tau")[0, 0] == -3 and log.joints("q_des")[0, 3] == 0.5
    assert log.meta.source == "real" and log.meta.rate_hz == pytest.approx(50.0) and log.meta.policy == "student"
    assert log.frame["time"].iloc[0] == 0.0


def test_time_unit_and_column_override(tmp_path):
    src = tmp_path / "go2_ms.csv"
    _unitree_csv(src, unit_scale=1e-3)  # timestamps in ms
    df = pd.read_csv(src).rename(columns={"vx_cmd": "cmd_forward"})
    df.to_csv(src, index=False)
    mapping = resolve_mapping("unitree", ["time_unit=ms", "cmd_vx=cmd_forward"])
    log = import_unitree(str(src), "baseline", mapping)
    assert log.meta.rate_hz == pytest.approx(50.0) and log.frame["cmd_vx"].iloc[0] == 0.6


def _run(*args):
    return subprocess.run([sys.executable, "-m", "lab.cli", "import-log", *args], capture_output=True, text=True,
                          timeout=120)


def test_cli_writes_a_schema_log_and_rejects_bad_ones(tmp_path, lab_main):
    src, out = tmp_path / "go2.csv", tmp_path / "real.parquet"
    _unitree_csv(src)
    proc = _run(str(src), "--config", "no_aux", "--mapping", "unitree", "--out", str(out))  # one real process
    assert proc.returncode == 0, proc.stderr
    assert RL.read(str(out)).meta.configuration == "no_aux"
    bad = pd.read_csv(src)
    for name, frame, needle in [
        ("missing.csv", bad.drop(columns=["tau_est_7"]), "lacks columns tau_est_7"),
        ("nan.csv", bad.assign(q_2=np.r_[np.nan, bad["q_2"].to_numpy()[1:]]), "NaN/inf in column q_FR_calf_joint"),
        ("time.csv", bad.assign(timestamp=bad["timestamp"].to_numpy()[::-1]), "time is not increasing"),
    ]:
        frame.to_csv(tmp_path / name, index=False)
        code, _, err = lab_main("import-log", tmp_path / name, "--config", "no_aux", "--out", tmp_path / f"{name}.parquet")
        assert code == 2 and needle in err and err.count("\n") == 1, err
        assert not (tmp_path / f"{name}.parquet").exists()
    code, _, err = lab_main("import-log", src, "--config", "x", "--map", "speed=v", "--out", out)
    assert code == 2 and "--map 'speed=v'" in err


def test_header_only_text_cells_and_oversize_logs_are_one_line(tmp_path, monkeypatch):
    import reports.import_unitree as IU
    from trainers.errors import UserInputError

    mapping = resolve_mapping("unitree")
    src = tmp_path / "go2.csv"
    _unitree_csv(src)
    header = tmp_path / "header.csv"
    header.write_text(src.read_text().splitlines()[0] + "\n")
    with pytest.raises(UserInputError, match="0 data row"):
        import_unitree(str(header), "baseline", mapping)
    frame = pd.read_csv(src)
    frame["dq_4"] = frame["dq_4"].astype(object)
    frame.loc[7, "dq_4"] = "high"
    text = tmp_path / "text.csv"
    frame.to_csv(text, index=False)
    with pytest.raises(UserInputError, match=r"column 'dq_4' holds a non-number at data row 8"):
        import_unitree(str(text), "baseline", mapping)
    frame = pd.read_csv(src)
    frame.loc[9, "q_2"] = float("nan")  # SDK index 2 is FR calf; the schema check counts data rows from 1 too
    empty = tmp_path / "empty.csv"
    frame.to_csv(empty, index=False)
    with pytest.raises(UserInputError, match=r"NaN/inf in column q_FR_calf_joint at data row 10"):
        import_unitree(str(empty), "baseline", mapping)
    wrong = tmp_path / "wrong.csv"
    wrong.write_text("a,b\n1,2\n")  # one row and none of the columns: the columns are the problem to name
    with pytest.raises(UserInputError, match="lacks columns"):
        import_unitree(str(wrong), "baseline", mapping)
    with pytest.raises(UserInputError, match="is a folder; give one log file"):
        import_unitree(str(tmp_path), "baseline", mapping)
    monkeypatch.setattr(IU, "MAX_LOG_BYTES", 1000)  # the size check comes before any read
    with pytest.raises(UserInputError, match="over the 0 MiB"):
        import_unitree(str(src), "baseline", mapping)
