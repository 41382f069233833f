"""`--pretrained NAME [--student]`: a shipped results folder used on a fresh store with no training."""

from __future__ import annotations

import json
import os

import pytest

from lab.store import tracking
from lab.cli import main
from trainers.errors import UserInputError


# DAgger on the teacher as trained: a smoke distillation without lab distill's default adaptation of the teacher
AS_TRAINED = {"com_reveal_s": 0.0, "adapt_iterations": 0}


@pytest.fixture(scope="module")
def shipped(smoke_teacher, tmp_path_factory):
    """A pretrained folder holding the smoke with_aux teacher and a tiny student of it, as results folders."""
    from lab.training.distill import distill
    from lab.results.export import export_results
    from trainers.student.dagger import DaggerConfig

    run_id, data = smoke_teacher
    root = tmp_path_factory.mktemp("pretrained")
    old = os.environ.get("IDH_DATA_DIR")
    os.environ["IDH_DATA_DIR"] = str(data)
    try:
        sid = distill(run_id, DaggerConfig(**AS_TRAINED, iterations=1, num_envs=4, steps=4, epochs=1, minibatches=2),
                      eval_steps=10, console=False)
        # GIFs of 10 policy steps: the shipped ones show 500 (rendering 500 costs ~15 s each here)
        export_results([tracking.get_run(run_id), tracking.get_run(sid)], str(root / "with_aux"), video_steps=10)
        export_results([tracking.get_run(run_id)], str(root / "baseline"), video_steps=10)  # a teacher alone
    finally:
        os.environ["IDH_DATA_DIR"] = old if old is not None else ""
        if old is None:
            os.environ.pop("IDH_DATA_DIR")
    return str(root), run_id


@pytest.mark.slow
def test_walk_check_eval_and_replay_of_a_pretrained_policy_on_an_empty_store(shipped, lab_env, monkeypatch,
                                                                             capsys, tmp_path):
    root, source = shipped
    monkeypatch.setenv("IDH_PRETRAINED_DIR", root)
    assert main(["walk-check", "--pretrained", "with_aux", "--eval-steps", "100", "--gait-envs", "2", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 1 and rows[0]["iteration"] == 3  # the shipped checkpoint, iteration 3 of the smoke run
    c = tracking.client()
    runs = c.search_runs([e.experiment_id for e in c.search_experiments()], max_results=10)
    assert {r.data.tags["idh.kind"] for r in runs} == {"teacher", "student"}  # imported on first use
    assert main(["eval", "--pretrained", "with_aux", "--steps", "20", "--out", str(tmp_path / "t.parquet")]) == 0
    assert main(["eval", "--pretrained", "with_aux", "--student", "--steps", "20",
                 "--out", str(tmp_path / "s.parquet")]) == 0
    assert main(["walk-check", "--pretrained", "with_aux", "--student", "--eval-steps", "100", "--gait-envs", "2"]) == 0
    assert main(["replay", "--pretrained", "with_aux", "--student", "--steps", "10",
                 "--save", str(tmp_path / "r.rrd"), "--video", str(tmp_path / "s.gif")]) == 0
    assert (tmp_path / "s.gif").is_file()
    assert len(c.search_runs([e.experiment_id for e in c.search_experiments()], max_results=10)) == 2  # once
    capsys.readouterr()


def test_unknown_names_and_a_missing_student_are_one_line(shipped, lab_env, monkeypatch, capsys, tmp_path):
    root, _ = shipped
    monkeypatch.setenv("IDH_PRETRAINED_DIR", root)
    for argv, message in ((["walk-check", "--pretrained", "nosuch"], "no such shipped policy (baseline, with_aux)"),
                          (["walk-check", "--pretrained", "baseline", "--student"], "no student is shipped with it"),
                          (["walk-check", "--student"], "--student goes with --pretrained NAME"),
                          (["eval", "--pretrained", "with_aux", "--run", "x", "--out", str(tmp_path / "x.parquet")],
                           "leave out --run and --policy")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err


def test_every_shipped_policy_is_intact_and_walked_when_it_was_made(monkeypatch):
    from lab.results.pretrained import available, pretrained_root
    from lab.results.read import read_runs

    monkeypatch.delenv("IDH_PRETRAINED_DIR", raising=False)  # the package's own folder
    assert "baseline" in available()  # shipped since the eighteenth session (lab/pretrained/baseline/COMMAND.txt)
    for name in available():
        folder = os.path.join(pretrained_root(), name)
        runs = read_runs(folder)  # every file checked against the manifest (sha256, size, weights_only)
        teachers = [r for r in runs if r.kind == "teacher"]
        assert len(teachers) == 1 and teachers[0].record["tags"]["idh.config"] == name
        walk = json.load(open(os.path.join(teachers[0].folder, "walk.json")))
        assert walk["walks"] == "yes" and os.path.isfile(os.path.join(teachers[0].folder, "gait.gif"))
        assert os.path.isfile(os.path.join(folder, "COMMAND.txt"))
        listed = [f["file"] for f in json.load(open(os.path.join(folder, "manifest.json")))["files"]]
        assert "COMMAND.txt" in listed, name  # checked like the runs' files: `seal` after editing it


def test_seal_lists_an_edited_command_and_refuses_a_folder_without_one(tmp_path):
    import shutil

    from lab.results.pretrained import pretrained_root, seal
    from lab.results.read import read_runs

    folder = tmp_path / "with_aux"
    shutil.copytree(os.path.join(pretrained_root(), "with_aux"), folder)
    with open(folder / "COMMAND.txt", "a") as f:
        f.write("# one more line\n")
    with pytest.raises(UserInputError, match="COMMAND.txt does not match its sha256"):
        read_runs(str(folder))
    manifest = seal(str(folder))
    assert len(read_runs(str(folder))) == 3 and manifest["files"][0]["file"] == "COMMAND.txt"
    os.remove(folder / "COMMAND.txt")
    with pytest.raises(UserInputError, match="no COMMAND.txt"):
        seal(str(folder))


def test_each_shipped_students_command_makes_its_settings_under_todays_defaults():
    """COMMAND.txt's `lab distill` line, parsed by the CLI's own parser against today's DaggerConfig defaults, gives
    exactly the settings the shipped student was distilled with (its distill.* params; one it lacks had its
    ADDED_DAGGER_FIELDS value): a default changed since (a2 -> a5: 200 -> 100 iterations) must be written out."""
    import argparse
    import dataclasses
    import shlex

    from lab.cli.training import distill_arguments
    from lab.results.pretrained import available, pretrained_root
    from lab.results.read import read_runs
    from lab.training.distill import dagger_config
    from trainers.student.dagger import unrecorded_settings

    before = unrecorded_settings()
    checked = 0
    for name in available():
        folder = os.path.join(pretrained_root(), name)
        students = [r for r in read_runs(folder) if r.kind == "student"]
        lines = [line for line in open(os.path.join(folder, "COMMAND.txt")) if line.startswith("lab distill ")]
        assert len(lines) == len(students) <= 1, name
        for student, line in zip(students, lines):
            p = argparse.ArgumentParser()
            distill_arguments(p)
            args = p.parse_args(shlex.split(line)[2:])
            assert args.teacher == student.record["tags"]["idh.teacher"], name
            made = {**dataclasses.asdict(dagger_config(args.set or (), args.iterations, args.envs)), "seed": args.seed}
            params = student.record["params"]
            recorded = {k: params.get(f"distill.{k}", before.get(k)) for k in made}
            assert {k: str(v) for k, v in made.items()} == {k: str(v) for k, v in recorded.items()}, name
            checked += 1
    assert checked == 3


def test_each_shipped_adaptations_command_makes_its_key_and_links_its_teacher():
    """COMMAND.txt's `lab adapt` line, parsed by the CLI's own parser, gives the key the shipped adaptation run was
    stored under (its adapt.* params: today's DaggerConfig defaults, the seed, the 2 threads of the box it was
    made on) and names its teacher; each shipped teacher has one."""
    import argparse
    import shlex

    from lab.cli.training import adapt_arguments
    from lab.results.pretrained import available, pretrained_root
    from lab.results.read import read_runs
    from lab.training.distill import dagger_config
    from lab.training.stored_adaptation import KEY_FIELDS, adaptation_key, key_hash

    checked = 0
    for name in available():
        folder = os.path.join(pretrained_root(), name)
        runs = read_runs(folder)
        adaptations = [r for r in runs if r.kind == "adaptation"]
        lines = [line for line in open(os.path.join(folder, "COMMAND.txt")) if line.startswith("lab adapt ")]
        assert len(lines) == len(adaptations) == 1, name
        p = argparse.ArgumentParser()
        adapt_arguments(p)
        args = p.parse_args(shlex.split(lines[0])[2:])
        record = adaptations[0].record
        teacher = next(r for r in runs if r.kind == "teacher")
        assert args.teacher == record["tags"]["idh.teacher"] == teacher.run_id, name
        key = {**adaptation_key(dagger_config(args.set or ()), args.seed), "torch_threads": 2}
        assert {f"adapt.{k}": str(v) for k, v in key.items()} == record["params"], name
        assert record["tags"]["idh.adaptation_key"] == key_hash(key) and set(KEY_FIELDS) < set(key), name
        checked += 1
    assert checked == 3


@pytest.mark.slow
def test_the_shipped_baseline_student_walks_by_the_verdict(lab_env, capsys):
    # the positive case of the verdict (the smoke teachers above and in test_walk_check.py are its negative):
    # the shipped student, exported ONNX on observations only, at evaluation seed 0 with 64 gait robots
    assert main(["walk-check", "--pretrained", "baseline", "--student", "--seed", "0", "--gait-envs", "64",
                 "--json"]) == 0
    out = capsys.readouterr()
    (row,) = json.loads(out.out)
    assert row["walks"] and row["trots"] and row["few_falls"], row
    assert sorted(r["cmd_vx"] for r in row["speed"]) == [-0.6, 0.6]
    assert all(abs(r["base_vx"] - r["cmd_vx"]) <= 0.1 for r in row["speed"]), row["speed"]
    assert "walks at 1 of 1 eval seeds (0 of 0): walks" in out.err
