"""Committed results that nothing can corrupt: a folder is checked whole before an import writes anything, an
import is all or nothing (and repairs what an older one left half-made), an export never mixes profiles or setups,
and a study run at another profile never writes into its committed folder."""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

from lab.cli import main
from lab.store import tracking
from lab.results.export import write_manifest
from lab.results.verify import MANIFEST
from tests.test_results import exported  # noqa: F401 - the module fixture: the smoke store's runs as a folder


def _copy(exported, tmp_path):  # noqa: F811
    out = tmp_path / "copy"
    shutil.copytree(exported[0], out)
    return out


def _runs(kind=None):
    c = tracking.client()
    ids = [e.experiment_id for e in c.search_experiments()]
    runs = c.search_runs(ids, max_results=100) if ids else []
    return [r for r in runs if kind is None or r.data.tags.get("idh.kind") == kind]


def _run_dir(out, kind):
    for d in sorted((out / "runs").iterdir()):
        if json.load(open(d / "run.json"))["tags"]["idh.kind"] == kind:
            return d
    raise AssertionError(kind)


def _refused(folder, capsys, needle):
    assert main(["results", "import", str(folder)]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1, err
    assert _runs() == []  # nothing written: no run, RUNNING or other


def _no_end_time(out):
    run = _run_dir(out, "teacher")
    rec = json.load(open(run / "run.json"))
    del rec["end_time"]
    (run / "run.json").write_text(json.dumps(rec))
    write_manifest(str(out))  # re-hashed: the manifest is right, the record is not


def _policy_unlisted(out):
    run = _run_dir(out, "teacher")
    os.remove(run / "policy.pt")
    write_manifest(str(out))


def _empty_file_list(out):
    manifest = json.load(open(out / MANIFEST))
    manifest["files"] = []
    (out / MANIFEST).write_text(json.dumps(manifest))


def _unlisted_encoder(out):
    manifest = json.load(open(out / MANIFEST))
    student = _run_dir(out, "student").name
    manifest["files"] = [f for f in manifest["files"] if f["file"] != f"runs/{student}/student/encoder.pt"]
    (out / MANIFEST).write_text(json.dumps(manifest))


def _entry_without_bytes(out):
    manifest = json.load(open(out / MANIFEST))
    del manifest["files"][3]["bytes"]
    (out / MANIFEST).write_text(json.dumps(manifest))


@pytest.mark.parametrize("damage, needle", [
    (_no_end_time, "run.json has no end_time (int)"),
    (_policy_unlisted, "policy.pt is not in the manifest, and a teacher needs it"),
    (_empty_file_list, "is not in manifest.json"),
    (_unlisted_encoder, "student/encoder.pt is not in manifest.json"),
    (_entry_without_bytes, "has no bytes; re-export the folder"),
])
def test_a_folder_that_is_not_whole_is_refused_in_one_line_with_nothing_written(exported, lab_env, tmp_path, capsys,  # noqa: F811
                                                                               damage, needle):
    out = _copy(exported, tmp_path)
    damage(out)
    _refused(out, capsys, needle)
    assert main(["results", "import", str(exported[0])]) == 0  # the pristine folder then imports whole
    assert {r.info.status for r in _runs()} == {"FINISHED"}


def test_the_pristine_folder_passes_the_same_checks(exported, lab_env):  # noqa: F811
    assert main(["results", "import", str(exported[0])]) == 0
    runs = _runs()
    assert len(runs) == len(json.load(open(exported[0] / MANIFEST))["runs"])
    assert all(r.info.status == "FINISHED" and "idh.importing" not in r.data.tags for r in runs)


def test_an_import_cut_off_midway_leaves_the_store_as_it_was(exported, lab_env, monkeypatch):  # noqa: F811
    import lab.results.importer as R

    real, calls = R._import_run, []

    def second_fails(c, run, *args):
        calls.append(run.run_id)
        if len(calls) == 2:
            raise OSError("disk full")
        return real(c, run, *args)

    monkeypatch.setattr(R, "_import_run", second_fails)
    with pytest.raises(OSError):
        R.import_results(str(exported[0]))
    assert _runs() == [] and not os.listdir(R.runs_dir())  # the first run and its folder were undone
    monkeypatch.setattr(R, "_import_run", real)
    assert {s for _, _, s in R.import_results(str(exported[0]))} == {"imported"}
    assert {r.info.status for r in _runs()} == {"FINISHED"}


def test_a_run_an_older_import_left_running_is_repaired_by_the_next(exported, lab_env, capsys):  # noqa: F811
    teacher = _run_dir(exported[0], "teacher").name
    c = tracking.client()  # what the older importer left: the run made, tagged with its source, never ended
    c.create_run(tracking.experiment_id("idh-smoke"), tags={"idh.source_run_id": teacher, "idh.kind": "teacher"})
    assert [r.info.status for r in _runs()] == ["RUNNING"]
    assert main(["runs"]) == 0
    assert "HALF-IMPORTED" in capsys.readouterr().out  # `lab runs` names it for what it is, before any repair
    assert main(["results", "import", str(exported[0])]) == 0
    assert "repaired 1 run(s) an earlier import left half-made" in capsys.readouterr().out
    assert {r.info.status for r in _runs()} == {"FINISHED"}
    assert sum(r.data.tags.get("idh.source_run_id") == teacher for r in _runs()) == 1


def test_a_live_importers_run_is_not_repaired(exported, lab_env):  # noqa: F811
    from lab.store.half_imports import _owner, half_imports

    c = tracking.client()
    rid = c.create_run(tracking.experiment_id("idh-smoke"), tags={"idh.source_run_id": "x", "idh.importing": _owner()})
    assert half_imports(c) == []  # this process owns it
    c.set_tag(rid.info.run_id, "idh.importing", f"{2 ** 22 + 17}@{_owner().split('@')[1]}")  # no such process
    assert [r.info.run_id for r in half_imports(c)] == [rid.info.run_id]


def test_an_export_never_mixes_profiles_or_setups_in_a_folder(exported, smoke_store, tmp_path, monkeypatch):  # noqa: F811
    from types import SimpleNamespace

    from lab.results.export import check_one_setup

    out = _copy(exported, tmp_path)
    teacher = json.load(open(_run_dir(out, "teacher") / "run.json"))

    def run(rid, **tags):
        return SimpleNamespace(info=SimpleNamespace(run_id=rid), data=SimpleNamespace(
            tags={**teacher["tags"], **tags}, params=teacher["params"]))

    check_one_setup([run(teacher["run_id"])], str(out))  # itself again: accepted
    check_one_setup([run("new1")], str(out))  # another seed of the same setup: accepted
    with pytest.raises(Exception, match=r"holds runs of profile smoke .* run new2 is profile cpu: export it into a "
                                         r"folder of its own"):
        check_one_setup([run("new2", **{"idh.profile": "cpu"})], str(out))
    with pytest.raises(Exception, match=r"setup 000000000000 \(another config\)"):
        check_one_setup([run("new3", **{"idh.config_hash": "000000000000"})], str(out))
    other = SimpleNamespace(**{**vars(run("new4", **{"idh.config_hash": "000000000000"}))})
    other.data.params = {**teacher["params"], "idh.w_dyn": "-0.1"}  # another point of a coefficient map: its own
    check_one_setup([other], str(out))


def test_a_study_at_another_profile_exports_beside_its_committed_folder(lab_env):
    from lab.store.paths import PROJECT_ROOT, data_dir
    from lab.sweep.spec import load_spec

    assert load_spec("paper").results == str(PROJECT_ROOT / "results" / "cpu-paper")
    smoke = load_spec("paper", profile="smoke")
    assert smoke.results == str(data_dir() / "results" / "cpu-paper-smoke")
    assert load_spec("paper", profile="cpu").results == str(PROJECT_ROOT / "results" / "cpu-paper")


@pytest.mark.slow
def test_the_smoke_paper_sweep_leaves_the_committed_results_untouched(tmp_path, lab_main):
    """`lab sweep --study paper --profile smoke`, cut to one point and seed (the study file's own results path,
    relative to the project): its export lands in the data dir; git sees results/ unchanged."""
    from lab.store.paths import PROJECT_ROOT, data_dir

    if shutil.which("git") is None or not os.path.exists(PROJECT_ROOT / ".git"):
        pytest.skip("not a git checkout")
    text = (PROJECT_ROOT / "studies" / "paper.toml").read_text()
    text = text.replace('seeds = [0, 1, 2, 3, 4]', 'seeds = [0]').replace(
        'points = ["baseline", "no_aux", "with_aux"]', 'points = ["with_aux"]')
    study = tmp_path / "paper.toml"
    # the teachers' export is what writes into results/: no student stage, no GIF
    study.write_text(text.split("[student]")[0].replace("results_video_seeds = [0]", "results_video_steps = 0"))

    def status():
        return subprocess.run(["git", "status", "--porcelain", "--", "results"], cwd=PROJECT_ROOT,
                              capture_output=True, text=True, check=True).stdout

    before = status()
    code, out, err = lab_main("sweep", "--study", study, "--profile", "smoke")
    assert code == 0, err[-2000:]
    assert status() == before
    assert f"exports into {data_dir() / 'results' / 'cpu-paper-smoke'}" in out
    assert len(json.load(open(data_dir() / "results" / "cpu-paper-smoke" / MANIFEST))["runs"]) == 1
