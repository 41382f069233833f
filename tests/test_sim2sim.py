"""`lab eval ... --set / --robot-xml`: a policy under conditions it was not trained on, as its own report column."""

from __future__ import annotations

from lab.cli import main
from reports import robot_log as RL
from trainers.robot.model import default_robot_xml

PD = ["--set", "env.robot.actuator=pd", "--set", "env.robot.kp=20", "--set", "env.robot.kd=0.5"]


def _contact_style_xml(tmp_path) -> str:
    """Our GO2 with Menagerie-style contacts (condim 6 feet, margins, a softer solimp, foot friction 0.4)."""
    text = open(default_robot_xml()).read()
    text = text.replace('<geom group="3" priority="1" condim="3" friction="0.8 0.02 0.01"/>',
                        '<geom group="3" priority="1" condim="6" margin="0.001" solimp="0.015 1 0.031" '
                        'friction="0.4 0.02 0.01"/>')
    path = tmp_path / "go2_contacts.xml"
    path.write_text(text)
    return str(path)


def test_each_condition_is_a_log_and_a_column_of_the_metric_table(smoke_teacher, tmp_path, monkeypatch, capsys):
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    logs = tmp_path / "logs"
    logs.mkdir()
    xml = _contact_style_xml(tmp_path)
    assert main(["eval", "--run", run_id, "--steps", "60", "--allow-unfinished", "--out", str(logs / "own.parquet")]) == 0
    assert main(["eval", "--run", run_id, "--steps", "60", "--allow-unfinished", *PD,
                 "--out", str(logs / "pd.parquet")]) == 0
    assert main(["eval", "--run", run_id, "--steps", "60", "--allow-unfinished", "--robot-xml", xml,
                 "--out", str(logs / "xml.parquet")]) == 0
    out = capsys.readouterr().out
    pd_label = "with_aux with env.robot.actuator=pd, env.robot.kp=20, env.robot.kd=0.5"
    assert RL.read(str(logs / "own.parquet")).meta.configuration == "with_aux"
    assert RL.read(str(logs / "pd.parquet")).meta.configuration == pd_label
    assert RL.read(str(logs / "xml.parquet")).meta.configuration == "with_aux with robot go2_contacts.xml"
    assert f"{pd_label}: does not walk on this log" in out  # 60 steps of a 3-iteration teacher
    own = RL.read(str(logs / "own.parquet")).frame
    assert not own.equals(RL.read(str(logs / "pd.parquet")).frame)  # another actuator: another rollout
    assert main(["report", "--table", "real_robot", "--format", "csv", "--logs", str(logs)]) == 0
    header = capsys.readouterr().out.splitlines()[0]
    assert pd_label in header and "with robot go2_contacts.xml" in header


def test_a_bad_condition_is_one_line_and_writes_nothing(smoke_teacher, tmp_path, monkeypatch, capsys):
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    for extra, message in ((["--set", "env.robot.actuatr=pd"], "env.robot.actuator"),
                           (["--set", "env.robot.actuator=spring"], "env.robot.actuator must be one of net, pd, plant, got 'spring'"),
                           (["--robot-xml", str(tmp_path)], "is a folder, not a file"),
                           (["--steps", "-5"], "--steps must be >= 1")):
        assert main(["eval", "--run", run_id, "--steps", "10", "--allow-unfinished", *extra,
                     "--out", str(tmp_path / "x.parquet")]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    assert main(["eval", "--run", run_id, "--steps", "10", "--out", str(tmp_path / "no" / "x.parquet")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "x.parquet").exists() and not (tmp_path / "no").exists()
