"""RESULTS.md's numbers are generated, never typed: its blocks, filled from a committed study folder, equal the
report of that folder on any machine. The fixture is the paper study's pipeline at smoke scale
(tests/fixtures/results-mini, `make results-mini`); the whole study is `make results-check`'s."""

from __future__ import annotations

import importlib.util
import os

from reports.generated_blocks import block_names

HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location("make_results_mini", os.path.join(HERE, "fixtures", "make_results_mini.py"))
mini = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mini)


def test_the_committed_page_equals_the_report_of_the_committed_study_folder(lab_main, tmp_path):
    code, out, err = lab_main("report", "--all", *mini.REPORT, "--out", tmp_path / "report", "--check-md", mini.PAGE)
    assert code == 0 and "every generated block equals the report" in out, err


def test_a_number_typed_over_in_the_page_is_named(lab_main, tmp_path):
    page = open(mini.PAGE).read()
    block = page.index("<!-- lab report: paper_rewards -->")
    row = page.index("| Action Rate", block)
    cell = page.index("|", row + 2)  # the paper's value, the first cell after the label
    typed = tmp_path / "page.md"
    typed.write_text(page[:cell + 1] + " 1.0 |" + page[page.index("|", cell + 1) + 1:])
    code, _, err = lab_main("report", "--all", *mini.REPORT, "--out", tmp_path / "report", "--check-md", typed)
    assert code == 1 and "block(s) paper_rewards differ from the report of" in err


def test_the_fixture_page_checks_every_block_of_results_md():
    results = block_names(open(os.path.join(mini.ROOT, "RESULTS.md")).read())
    assert results == block_names(open(mini.PAGE).read())
    assert {"study_runs", "paper_rewards", "paper_real_robot", "rewards", "real_robot", "real_robot_teachers"} <= set(results)


def test_the_fixture_holds_the_pipeline_of_the_paper_study_at_smoke_scale():
    from lab.results.read import read_runs

    runs = read_runs(mini.FOLDER)
    kinds = sorted((r.record["tags"]["idh.config"], r.record["tags"]["idh.seed"], r.kind) for r in runs)
    assert kinds == sorted((c, s, k) for c in ("baseline", "no_aux", "with_aux") for s in ("0", "1")
                           for k in ("teacher", "student"))
    logs = [sorted(os.listdir(os.path.join(r.folder, "logs"))) for r in runs]
    assert len(logs) == 12 and all(len(files) == 2 for files in logs)  # each run: its 2 protocol logs


def test_git_ignores_no_file_that_a_committed_results_folder_lists():
    """A fresh clone must hold every file of a committed study (a `logs/` rule once kept its robot logs out)."""
    import glob
    import json
    import shutil
    import subprocess

    import pytest

    if shutil.which("git") is None or not os.path.isdir(os.path.join(mini.ROOT, ".git")) and not os.path.isfile(
            os.path.join(mini.ROOT, ".git")):
        pytest.skip("not a git checkout")
    manifests = [*glob.glob(os.path.join(mini.ROOT, "results", "*", "manifest.json")),
                 *glob.glob(os.path.join(mini.ROOT, "lab", "pretrained", "*", "manifest.json")),
                 os.path.join(mini.FOLDER, "manifest.json")]
    listed = [os.path.relpath(os.path.join(os.path.dirname(m), f["file"]), mini.ROOT)
              for m in manifests for f in json.load(open(m))["files"]]
    assert any("/logs/" in p for p in listed)  # the robot logs are among them

    def ignored(paths):
        out = subprocess.run(["git", "check-ignore", "--no-index", "--stdin"], cwd=mini.ROOT, input="\n".join(paths),
                             capture_output=True, text=True)
        return out.stdout.split()

    assert ignored(["data/runs/x/model_1.pt", "logs/queue.log"]) == ["data/runs/x/model_1.pt", "logs/queue.log"]
    assert ignored(listed) == []


def test_a_report_of_the_students_logs_alone_names_the_students_that_do_not_walk(lab_main, tmp_path):
    """`--policy student` reads the students' logs only; their captions name the failing students as the split
    report's do (the fixture's six students all fail their smoke walk-check)."""
    code, _, err = lab_main("report", "--all", *mini.REPORT, "--policy", "student", "--out", tmp_path / "s")
    assert code == 0, err
    caption = (tmp_path / "s" / "real_robot.md").read_text()
    assert "Students that do not walk at the evaluation seeds (idh.walks = no), counted in their columns: 6 of 6" in caption
    assert "Table IV (robot logs of the students)" in (tmp_path / "s" / "paper_real_robot.md").read_text()
    code, _, err = lab_main("report", "--all", *mini.REPORT, "--policy", "teacher", "--out", tmp_path / "t")
    assert code == 0, err
    assert "Students that do not walk" not in (tmp_path / "t" / "real_robot.md").read_text()


def test_a_page_whose_window_sentence_says_another_window_is_refused(lab_main, tmp_path):
    """Table III's window is stated in a generated block: a page that says 100 iterations over tables of 2 fails."""
    page = open(mini.PAGE).read()
    said = "over each teacher's last 2 logged iterations"
    assert said in page
    other = tmp_path / "page.md"
    other.write_text(page.replace(said, "over each teacher's last 100 logged iterations"))
    code, _, err = lab_main("report", "--all", *mini.REPORT, "--out", tmp_path / "report", "--check-md", other)
    assert code == 1 and "block(s) reward_window differ from the report of" in err


def test_table_iii_window_is_declared_once():
    """`lab report --last-k`'s default and the studies' objective.last_k default are CONVERGED_WINDOW; no study file
    states a window of its own (RESULTS.md's sentence is the generated block above)."""
    import glob
    import tomllib

    from lab.cli import build_parser
    from reports.paper_values import CONVERGED_WINDOW

    assert CONVERGED_WINDOW == 50
    args = build_parser().parse_args(["report", "--all", "--out", "x"])
    assert args.last_k == CONVERGED_WINDOW
    for path in glob.glob(os.path.join(mini.ROOT, "studies", "*.toml")):
        assert "last_k" not in tomllib.load(open(path, "rb")).get("objective", {}), path
