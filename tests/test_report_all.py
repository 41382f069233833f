"""Reward table on hand-made histories; the whole `lab report --all` bundle from smoke runs and sim logs."""

from __future__ import annotations

import json
import math
import os

import pandas as pd
import pytest

from reports.figures import CURVE_PANELS, curves_figure
from reports.reward_table import reward_table
from trainers.names import REWARD_TERMS, episode_sum_key


def _hist():
    rows = []
    for config, offset in (("baseline", 0.0), ("with_aux", 1.0)):
        for seed in range(3):
            rid = f"{config}-{seed}"
            for step in range(10):
                for term in REWARD_TERMS:
                    # last 4 steps average to offset + seed (steps 6..9 hold offset + seed +- 0.5)
                    value = -100.0 if step < 6 else offset + seed + (0.5 if step % 2 else -0.5)
                    rows.append((rid, config, seed, episode_sum_key(term), step, value))
    return pd.DataFrame(rows, columns=["run_id", "config", "seed", "metric", "step", "value"])


def test_reward_table_cells_are_seed_means_of_last_k_means():
    t = reward_table(_hist(), last_k=4, pvalues=True)
    assert t.columns == ["Base", "Dynamics w/ Aux"] or t.columns == ["Baseline", "Dynamics w/ Aux"]
    assert [r.label for r in t.rows][:3] == ["Tracking Linear Vel", "Tracking Angular Vel", "Orientation"]
    assert len(t.rows) == 16  # no dynamics term in these runs
    row = t.rows[0]
    assert row.values == pytest.approx([1.0, 2.0])  # seeds 0, 1, 2 -> mean 1; +1 for with_aux
    # t interval of (0, 1, 2): 1 +- 4.3027 * 1 / sqrt(3)
    assert row.intervals[0] == pytest.approx((1 - 2.4841, 1 + 2.4841), abs=1e-3)
    assert t.marks()[0] == ["second", "best"]
    assert "Baseline: seeds 0, 1, 2" in t.caption or "Base: seeds 0, 1, 2" in t.caption
    one_seed = reward_table(_hist().query("seed == 0"), last_k=4)
    assert "seed 0;" in one_seed.caption and "seeds 0" not in one_seed.caption  # one seed: no plural, no interval
    assert all(math.isnan(lo) for lo, _ in one_seed.rows[0].intervals)
    assert any("Welch p vs baseline" in n for n in t.notes)


def test_curves_figure_has_four_panels(tmp_path):
    paths = curves_figure(_hist(), str(tmp_path / "curves"))
    assert [os.path.splitext(p)[1] for p in paths] == [".png", ".pdf"] and all(os.path.getsize(p) > 1000 for p in paths)
    assert len(CURVE_PANELS) == 4


def test_a_figure_drawn_twice_from_the_same_runs_is_the_same_file(tmp_path, monkeypatch):
    import time

    first = curves_figure(_hist(), str(tmp_path / "a"))
    # a PDF's default creation date has second resolution: a later second must not change the file
    real = time.time
    monkeypatch.setattr(time, "time", lambda: real() + 3600.0)
    second = curves_figure(_hist(), str(tmp_path / "b"))
    for p, q in zip(first, second):
        assert open(p, "rb").read() == open(q, "rb").read(), os.path.basename(p)


@pytest.mark.slow
def test_report_all_bundle(smoke_store, tmp_path, monkeypatch, capsys):
    from lab.cli import main

    data, env = smoke_store
    out = tmp_path / "bundle"
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    assert main(["report", "--all", "--out", str(out), "--last-k", "2", "--video-steps", "10"]) == 0, \
        capsys.readouterr().err
    names = set(os.listdir(out))
    assert {"rewards.tex", "rewards.md", "rewards.csv", "real_robot.tex", "real_robot.md", "real_robot.csv",
            "curves.png", "curves.pdf", "real_robot.png", "real_robot.pdf", "index.md", "manifest.json",
            "rewards_iqm.md", "rewards_iqm.csv", "real_robot_iqm.tex", "paper_rewards.md", "paper_real_robot.md"} <= names
    assert "| Action Rate | Dynamics w/ Aux | +15.2% |" in (out / "paper_rewards.md").read_text()  # the paper's -1.23 vs -1.45
    iqm_md = (out / "rewards_iqm.md").read_text()
    assert "| Reward | Baseline IQM | Dynamics w/o Aux IQM | Dynamics w/ Aux IQM | P(Dynamics w/o Aux better) |" in iqm_md
    manifest = json.loads((out / "manifest.json").read_text())
    assert {r["config"] for r in manifest["runs"]} == {"baseline", "no_aux", "with_aux"}
    assert all(len(r["config_hash"]) == 12 and r["git_sha"] for r in manifest["runs"])
    assert {lg["configuration"] for lg in manifest["logs"]} == {"baseline", "no_aux", "with_aux"}
    md = (out / "rewards.md").read_text()
    assert "| Tracking Linear Vel |" in md and "Dynamics w/o Aux" in md and "| Dynamics |" in md
    assert "\\toprule" in (out / "rewards.tex").read_text()
    import imageio.v3 as iio

    index = (out / "index.md").read_text()
    for config in ("baseline", "no_aux", "with_aux"):  # one GIF per configuration: 10 steps at 25 fps = 5 frames
        frames = iio.imread(out / f"gait_{config}.gif", index=None)
        assert frames.shape[1:] == (240, 320, 3) and f"![{config}](gait_{config}.gif)" in index


def test_report_names_the_missing_configuration(smoke_store, tmp_path, monkeypatch, capsys):
    from lab.cli import main

    data, env = smoke_store
    logs = tmp_path / "logs"
    logs.mkdir()
    for name in ("baseline", "with_aux"):
        (logs / f"{name}.parquet").write_bytes((data / "logs" / f"{name}.parquet").read_bytes())
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    assert main(["report", "--all", "--out", str(tmp_path / "b"), "--logs", str(logs)]) == 2
    err = capsys.readouterr().err
    assert "no robot logs of configuration no_aux" in err and "lab eval" in err
    assert err.count("\n") == 1 and not (tmp_path / "b").exists()


def test_where_selects_runs_by_their_config_and_refuses_an_unknown_key(smoke_store, monkeypatch, capsys):
    from lab.cli import main

    data, _ = smoke_store
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    assert main(["report", "--table", "rewards", "--last-k", "2", "--where", "idh.head=true", "--format", "csv"]) == 0
    header = capsys.readouterr().out.splitlines()[0]
    assert "Baseline" not in header and "Dynamics w/o Aux" in header and "Dynamics w/ Aux" in header  # no head: out
    assert main(["report", "--table", "rewards", "--where", "run.nosuch=1"]) == 2
    err = capsys.readouterr().err
    assert "--where run.nosuch: no selected run records this key" in err and err.count("\n") == 1
    assert main(["report", "--table", "rewards", "--where", "ppo.gamma=0.5"]) == 2
    assert "no finished training run matches --where ppo.gamma=0.5" in capsys.readouterr().err


def test_with_students_logs_beside_the_teachers_the_metric_tables_are_the_students_and_the_teachers_follow(
        smoke_store, tmp_path, monkeypatch):
    from lab.reporting.report import report_all
    from reports import robot_log as RL

    data, _ = smoke_store
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    logs = tmp_path / "logs"
    logs.mkdir()
    for config in ("baseline", "no_aux", "with_aux"):  # each teacher's 60-step log, and a "student" log of 40 steps
        teacher = RL.read(str(data / "logs" / f"{config}.parquet"))
        RL.write(teacher, str(logs / f"{config}.parquet"))
        student = RL.RobotLog(RL.LogMeta(config, f"student-{config}", "sim", teacher.meta.rate_hz, "student"),
                              teacher.frame.iloc[:40].reset_index(drop=True))
        RL.write(student, str(logs / f"{config}_student.parquet"))
    out = tmp_path / "bundle"
    result = report_all(str(out), logs=[str(logs)], last_k=2, log_to_mlflow=False, videos=False)
    students, teachers = (out / "real_robot.md").read_text(), (out / "real_robot_teachers.md").read_text()
    assert "Dynamics w/ Aux: 1 policy, 1 log, 40 steps" in students and "Dynamics w/ Aux: 1 policy, 1 log, 60 steps" in teachers
    assert "Table IV (robot logs of the students)" in (out / "paper_real_robot.md").read_text()
    index = (out / "index.md").read_text()
    assert index.index("(robot logs (students))") < index.index("(robot logs of the teachers)")
    assert sorted(lg["policy"] for lg in result["manifest"]["logs"]) == ["student"] * 3 + ["teacher"] * 3
    (logs / "no_aux_student.parquet").unlink()  # a configuration without its student's log: one line, not a mix
    with pytest.raises(Exception, match="no robot logs of a no_aux student"):
        report_all(str(tmp_path / "b2"), logs=[str(logs)], last_k=2, log_to_mlflow=False, videos=False)
    assert not (tmp_path / "b2").exists()


def test_the_captions_name_the_teachers_that_do_not_walk():
    from types import SimpleNamespace

    from lab.reporting.report import walk_note

    def run(config, seed, rid, walks):
        tags = {"idh.config": config, "idh.seed": str(seed), **({"idh.walks": walks} if walks else {})}
        return SimpleNamespace(info=SimpleNamespace(run_id=rid), data=SimpleNamespace(tags=tags))

    walking = [run("baseline", 0, "a" * 32, "yes"), run("with_aux", 1, "b" * 32, "yes")]
    assert walk_note(walking) == ""
    both = walking + [run("with_aux", 3, "c" * 32, "no"), run("baseline", 3, "d" * 32, "no"), run("no_aux", 0, "e", None)]
    assert walk_note(both) == (" Teachers that do not walk at the evaluation seeds (idh.walks = no), counted in their "
                               "columns: 2 of 5, Baseline seed 3 (dddddddd), Dynamics w/ Aux seed 3 (cccccccc).")


def test_the_students_captions_name_the_students_that_do_not_walk():
    from lab.reporting.report import student_walk_note
    from reports.study_runs import StudyRow

    def row(config, seed, student, walks):
        return StudyRow(config=config, seed=seed, teacher="t" * 32, iteration=241, iterations=241, teacher_walks="yes",
                        teacher_seeds_walked=3.0, teacher_minutes=30.0, teacher_env_steps=0, student=student,
                        student_walks=walks)

    walking = [row("baseline", 0, "a" * 32, "yes"), row("no_aux", 2, "", "")]  # the second has no student yet
    assert student_walk_note(walking) == ""
    rows = walking + [row("with_aux", 1, "b" * 32, "no"), row("baseline", 4, "c" * 32, "no")]
    assert student_walk_note(rows) == (" Students that do not walk at the evaluation seeds (idh.walks = no), counted in "
                                       "their columns: 2 of 3, Dynamics w/ Aux seed 1 (bbbbbbbb), Baseline seed 4 (cccccccc).")
