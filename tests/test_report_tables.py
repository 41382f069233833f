"""Intervals, Welch's test, ranking with ties and direction, LaTeX/Markdown/CSV, the real-robot table."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from reports import robot_log as RL
from reports.real_robot import measure_logs, real_robot_table
from reports.stats import mean_ci, rank_marks, welch_p
from reports.tables import Row, Table, latex_escape, to_csv, to_latex, to_markdown


def test_t_interval_on_a_known_sample():
    m, lo, hi = mean_ci([1, 2, 3, 4, 5])
    # s = sqrt(2.5) = 1.5811, t(0.975, 4) = 2.7764: half width 2.7764 * 1.5811 / sqrt(5) = 1.9632
    assert m == 3 and lo == pytest.approx(3 - 1.9632, abs=1e-4) and hi == pytest.approx(3 + 1.9632, abs=1e-4)
    assert math.isnan(mean_ci([2.0])[1])


def test_welch_p_by_hand():
    # means 2 and 5.5, variances 1 and 5/3: t = -3.5 / sqrt(1/3 + 5/12) = -4.0415, df = 4.96 -> p ~ 0.0101
    assert welch_p([1, 2, 3], [4, 5, 6, 7]) == pytest.approx(0.0101, abs=5e-4)
    assert math.isnan(welch_p([1], [2, 3]))


def test_ranking_direction_and_ties():
    assert rank_marks([16.90, 16.62, 16.58], True, 2) == ["best", "second", ""]
    assert rank_marks([-0.047, -0.018, -0.030], True, 3) == ["", "best", "second"]  # less negative is better
    assert rank_marks([0.273, 0.230, 0.229], False, 3) == ["", "second", "best"]  # lower is better
    assert rank_marks([-0.16, -0.14, -0.16], True, 2) == ["second", "best", "second"]  # tied second
    assert rank_marks([1.0001, 1.0004, 0.5], True, 3) == ["best", "best", "second"]  # equal when shown
    assert rank_marks([float("nan"), 2.0, 1.0], True, 1) == ["", "best", "second"]


def test_latex_escapes_and_uses_booktabs():
    assert latex_escape("a_b & 5% #1 {x}") == r"a\_b \& 5\% \#1 \{x\}"
    t = Table("T", ["Base", "w/ Aux_1"], [Row("Torque_Mean", [2.0, 1.0], False, 1, unit="N m")], caption="c_1")
    tex = to_latex(t)
    assert r"\toprule" in tex and r"\midrule" in tex and r"\bottomrule" in tex and r"\hline" not in tex
    assert r"w/ Aux\_1" in tex and r"Torque\_Mean" in tex and r"\caption{c\_1}" in tex
    assert r"\textbf{1.0}" in tex and r"\underline{2.0}" in tex and r"$\downarrow$" in tex
    md, csv_text = to_markdown(t), to_csv(t)
    assert "**1.0**" in md and "<u>2.0</u>" in md
    assert csv_text.splitlines()[1].startswith("Torque_Mean,N m,False,2.0,nan,nan,second,1.0,nan,nan,best")


def _log(config, scale, n=200, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 50.0
    data = {"time": t}
    for j in RL.joint_columns("q"):
        data[j] = 0.1 * np.sin(2 * np.pi * 2 * t)
    for j in RL.joint_columns("q_des"):
        data[j] = 0.1 * np.sin(2 * np.pi * 2 * t) + scale * 0.05 * rng.normal(size=n)
    for j in RL.joint_columns("dq"):
        data[j] = scale * rng.normal(size=n)
    for j in RL.joint_columns("tau"):
        data[j] = scale * 3 * rng.normal(size=n)
    data.update(cmd_vx=np.full(n, 0.6), cmd_vy=np.zeros(n), cmd_wz=np.zeros(n))
    return RL.RobotLog(RL.LogMeta(config, f"run-{config}-{seed}", "sim", 50.0), pd.DataFrame(data))


def test_real_robot_table_from_logs(tmp_path, capsys):
    for i, (config, scale) in enumerate([("baseline", 1.5), ("with_aux", 1.0), ("no_aux", 1.2)] * 2):
        RL.write(_log(config, scale, seed=i), str(tmp_path / f"{config}_{i}.parquet"))
    table, used = real_robot_table(measure_logs([str(tmp_path)]))
    assert table.columns == ["Baseline", "Dynamics w/o Aux", "Dynamics w/ Aux"]
    assert [len(v) for v in used.values()] == [2, 2, 2]
    torque = next(r for r in table.rows if r.label == "Torque Mean")
    assert torque.values[2] < torque.values[1] < torque.values[0]  # smaller scale, smaller torque
    assert table.marks()[1] == ["", "second", "best"]
    assert all(not math.isnan(lo) for lo, _ in torque.intervals)
    assert "0.8 x its torque limit (23.7, 45.43 N m)" in table.caption
    assert "Dynamics w/ Aux: 2 policies, 2 logs," in table.caption  # run-with_aux-1 and -4: two policies
    from lab.cli import main

    assert main(["report", "--table", "real_robot", "--logs", str(tmp_path), "--format", "latex", "--out",
                 str(tmp_path / "out")]) == 0, capsys.readouterr().err
    tex = (tmp_path / "out" / "real_robot.tex").read_text()
    assert "Safe Occupancy Zone [\\%] $\\uparrow$" in tex and "\\toprule" in tex


def test_real_robot_bad_inputs(tmp_path, capsys):
    from lab.cli import main  # in-process (a CLI start costs 4-8 s here; test_cli.py keeps one real process)

    assert main(["report", "--table", "real_robot", "--logs", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err
    assert "neither a file nor a folder" in err and err.count("\n") == 1
    (tmp_path / "empty").mkdir()

    assert main(["report", "--table", "real_robot", "--logs", str(tmp_path / "empty")]) == 2
    assert "no robot logs" in capsys.readouterr().err


def test_real_robot_iqm_table_from_the_cli(tmp_path, capsys):
    from lab.cli import main

    for i, (config, scale) in enumerate([("baseline", 1.5), ("with_aux", 1.0), ("no_aux", 1.2)] * 3):
        RL.write(_log(config, scale, seed=i), str(tmp_path / f"{config}_{i}.parquet"))
    assert main(["report", "--table", "real_robot_iqm", "--logs", str(tmp_path)]) == 0
    md = capsys.readouterr().out
    assert "| Metric | Baseline IQM | Dynamics w/o Aux IQM | Dynamics w/ Aux IQM | P(Dynamics w/o Aux better) |" in md
    # with_aux's logs have the smallest torque scale: each of its 3 logs beats each baseline log (P = 1, interval too)
    torque = next(line for line in md.splitlines() if line.startswith("| Torque Mean"))
    assert torque.rstrip(" |").endswith("1.00 [1.00, 1.00]"), torque


def test_logs_carry_the_policy_that_drove_them_and_the_table_takes_one_kind(tmp_path, capsys):
    from lab.cli import main
    from trainers.errors import UserInputError

    for i, config in enumerate(("baseline", "with_aux")):
        teacher = _log(config, 1.0, seed=i)
        teacher.meta.policy = "teacher"
        RL.write(teacher, str(tmp_path / f"{config}.parquet"))
    student = _log("with_aux", 2.0, n=120, seed=5)
    student.meta.policy = "student"
    RL.write(student, str(tmp_path / "with_aux_student.parquet"))
    assert RL.read(str(tmp_path / "with_aux_student.parquet")).meta.policy == "student"
    assert [len(v) for v in measure_logs([str(tmp_path)]).logs.values()] == [1, 2]  # every log: with_aux pools two
    only = measure_logs([str(tmp_path)], policy="student")
    assert list(only.logs) == ["with_aux"] and len(only.logs["with_aux"][0].frame) == 120
    assert main(["report", "--table", "real_robot", "--logs", str(tmp_path), "--policy", "teacher"]) == 0
    assert "Baseline: 1 policy, 1 log, 200 steps; Dynamics w/ Aux: 1 policy, 1 log, 200 steps" in capsys.readouterr().out
    (tmp_path / "with_aux_student.parquet").unlink()
    with pytest.raises(UserInputError, match=r"no robot logs of a student in .*lab eval --policy DIR/policy.onnx"):
        measure_logs([str(tmp_path)], policy="student")
    student.meta.policy = "robot"
    with pytest.raises(UserInputError, match="policy must be teacher, student or empty, got 'robot'"):
        RL.write(student, str(tmp_path / "bad.parquet"))
    assert not (tmp_path / "bad.parquet").exists()
