"""`lab results export / import` and `lab report --from`: runs as files, back into an empty store, same tables."""

from __future__ import annotations

import json
import os
import shutil

import pytest
import torch

from lab.store import tracking
from lab.cli import main
from trainers.errors import UserInputError
from lab.results.export import export_results, runs_to_export
from lab.results.read import ResultSet
from lab.results.verify import MANIFEST, verify
from lab.reporting.report import table_text
from reports import robot_log as RL


# DAgger on the teacher as trained: a smoke distillation without lab distill's default adaptation of the teacher
AS_TRAINED = {"com_reveal_s": 0.0, "adapt_iterations": 0}


@pytest.fixture(scope="module")
def exported(smoke_store, tmp_path_factory):
    """The smoke store's teachers plus a tiny student of the with_aux one, exported: (folder, store data dir,
    {run id: metric point count})."""
    from lab.training.distill import distill
    from trainers.student.dagger import DaggerConfig

    data, _ = smoke_store
    out = tmp_path_factory.mktemp("results") / "smoke"
    old = os.environ.get("IDH_DATA_DIR")
    os.environ["IDH_DATA_DIR"] = str(data)
    try:
        runs = runs_to_export(experiment="idh-smoke")
        teacher = next(r for r in runs if r.data.tags["idh.config"] == "with_aux" and r.data.tags["idh.kind"] == "teacher")
        if not any(r.data.tags["idh.kind"] == "student" for r in runs):
            distill(teacher.info.run_id, DaggerConfig(**AS_TRAINED, iterations=2, num_envs=4, steps=4, epochs=1, minibatches=2),
                    eval_steps=10, console=False)
            runs = runs_to_export(experiment="idh-smoke")
        student = next(r for r in runs if r.data.tags["idh.kind"] == "student")
        student_logs = out.parent / "student_logs"  # a log the student drove (`lab eval --policy` writes such)
        student_logs.mkdir(exist_ok=True)
        log = RL.read(str(data / "logs" / "with_aux.parquet"))
        log.meta.run_id, log.meta.policy = student.info.run_id, "student"
        RL.write(log, str(student_logs / "with_aux_student.parquet"))
        export_results(runs, str(out), logs_dirs=[str(data / "logs"), str(student_logs)], video_steps=10)
        points = {r.info.run_id: sum(len(tracking.client().get_metric_history(r.info.run_id, k)) for k in r.data.metrics)
                  for r in runs}
        tables = {"rewards": table_text("rewards", "csv"), "real_robot": table_text("real_robot", "csv", policy="teacher")}
    finally:
        os.environ["IDH_DATA_DIR"] = old if old is not None else ""
        if old is None:
            os.environ.pop("IDH_DATA_DIR")
    return out, points, tables


def test_the_folder_holds_each_run_and_a_manifest_of_every_file(exported):
    out, points, _ = exported
    manifest = verify(str(out))
    assert sorted(manifest["runs"]) == sorted(points)
    listed = {f["file"] for f in manifest["files"]}
    on_disk = {os.path.relpath(os.path.join(r, n), out) for r, _, ns in os.walk(out) for n in ns} - {MANIFEST}
    assert listed == on_disk and manifest["bytes"] == sum(f["bytes"] for f in manifest["files"])
    kinds = {json.load(open(out / "runs" / rid / "run.json"))["tags"]["idh.kind"]: rid for rid in points}
    teacher, student = out / "runs" / kinds["teacher"], out / "runs" / kinds["student"]
    policy = torch.load(teacher / "policy.pt", weights_only=True)
    assert set(policy) >= {"actor_state_dict", "iter", "checkpoint"} and "critic_state_dict" not in policy
    assert "optimizer_state_dict" not in policy
    assert (student / "student" / "policy.onnx").is_file() and (student / "student" / "encoder.pt").is_file()
    assert (teacher / "gait.gif").is_file() and (student / "student" / "gait.gif").is_file()
    assert [RL.read(str(p)).meta.policy for p in (student / "logs").glob("*.parquet")] == ["student"]
    assert {RL.read(str(p)).meta.policy for p in (teacher / "logs").glob("*.parquet")} == {"teacher"}


def test_report_from_a_folder_shows_the_exported_gait_of_each_configuration(exported, tmp_path):
    from lab.reporting.report import report_all

    out, _, _ = exported
    source = ResultSet(str(out))
    with pytest.raises(UserInputError, match="no robot logs of a baseline student in .*report one kind with --policy teacher"):
        report_all(str(tmp_path / "r"), source=source, log_to_mlflow=False, last_k=2)  # with_aux's student only
    result = report_all(str(tmp_path / "r"), source=source, log_to_mlflow=False, last_k=2, policy="teacher")
    assert "## Performance Metrics Comparison (robot logs (teachers))" in (tmp_path / "r" / "index.md").read_text()
    teachers = {}
    for r in sorted((r for r in source.runs if r.kind == "teacher"), key=lambda r: -int(r.record["tags"]["idh.seed"])):
        teachers[r.record["tags"]["idh.config"]] = r  # each configuration's lowest seed
    assert set(teachers) == {"baseline", "no_aux", "with_aux"}
    for config, run in teachers.items():  # its exported GIF, copied
        assert (tmp_path / "r" / f"gait_{config}.gif").read_bytes() == (out / "runs" / run.run_id / "gait.gif").read_bytes()
    assert str(tmp_path / "r" / "gait_with_aux.gif") in result["written"]


def test_no_video_exports_no_gif_and_the_report_says_so_in_its_index(exported, tmp_path):
    from lab.reporting.report import report_all

    import shutil

    from lab.results.export import write_manifest

    out, _, _ = exported
    source = ResultSet(str(out))
    quiet = tmp_path / "novideo"
    shutil.copytree(out, quiet)  # the folder as `lab results export --no-video` leaves it: no GIF anywhere
    for gif in quiet.rglob("gait.gif"):
        gif.unlink()
    write_manifest(str(quiet))
    result = report_all(str(tmp_path / "r"), source=ResultSet(str(quiet)), log_to_mlflow=False, last_k=2,
                        policy="teacher")
    index = (tmp_path / "r" / "index.md").read_text()
    assert not list((tmp_path / "r").glob("gait_*.gif")) and not any(p.endswith(".gif") for p in result["written"])
    for config in ("baseline", "no_aux", "with_aux"):
        assert f"- {config} seed " in index and "no gait.gif in the results folder (exported with --no-video)" in index
    none = report_all(str(tmp_path / "r2"), source=source, log_to_mlflow=False, last_k=2, videos=False, policy="teacher")
    assert "## Gait" not in (tmp_path / "r2" / "index.md").read_text() and not any(
        p.endswith(".gif") for p in none["written"])


def test_export_no_video_writes_no_gif(smoke_store, tmp_path):
    from lab.results.export import export_results, runs_to_export

    data, _ = smoke_store
    old = os.environ.get("IDH_DATA_DIR")
    os.environ["IDH_DATA_DIR"] = str(data)
    try:
        runs = [r for r in runs_to_export(experiment="idh-smoke") if r.data.tags["idh.kind"] == "teacher"][:1]
        export_results(runs, str(tmp_path / "nv"), video=False)
    finally:
        os.environ["IDH_DATA_DIR"] = old if old is not None else ""
        if old is None:
            os.environ.pop("IDH_DATA_DIR")
    assert verify(str(tmp_path / "nv"))["runs"] and not list((tmp_path / "nv").rglob("*.gif"))


def test_a_robot_log_table_from_a_folder_without_logs_names_the_folder(smoke_store, tmp_path, lab_env, capsys):
    data, _ = smoke_store
    old = os.environ["IDH_DATA_DIR"]
    os.environ["IDH_DATA_DIR"] = str(data)
    try:  # exported without its robot logs (none in the folder searched)
        runs = [r for r in runs_to_export(experiment="idh-smoke") if r.data.tags["idh.kind"] == "teacher"][:1]
        export_results(runs, str(tmp_path / "nologs"), logs_dirs=[str(tmp_path)], video=False)
    finally:
        os.environ["IDH_DATA_DIR"] = old
    assert main(["report", "--table", "real_robot", "--from", str(tmp_path / "nologs")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: results folder {tmp_path / 'nologs'} holds no robot logs") and "\n" not in err


def test_export_import_report_equals_the_original_cell_for_cell(exported, lab_env, capsys):
    out, points, tables = exported
    assert main(["results", "import", str(out)]) == 0  # into the empty store of lab_env
    first = capsys.readouterr().out.splitlines()
    assert len(first) == len(points) and all(": imported as " in line for line in first)
    c = tracking.client()
    restored = {r.data.tags["idh.source_run_id"]: r for r in
                c.search_runs([e.experiment_id for e in c.search_experiments()], max_results=100)}
    assert set(restored) == set(points)
    for source, run in restored.items():  # every metric with every step
        assert sum(len(c.get_metric_history(run.info.run_id, k)) for k in run.data.metrics) == points[source]
    student = next(r for r in restored.values() if r.data.tags["idh.kind"] == "student")
    assert restored[student.data.tags["idh.source_run_id"]] is student
    assert student.data.tags["idh.teacher"] in {r.info.run_id for r in restored.values()}  # the imported teacher
    for name, text in tables.items():
        policy = {"policy": "teacher"} if name == "real_robot" else {}
        assert table_text(name, "csv", **policy) == text  # from the restored store
        assert table_text(name, "csv", source=ResultSet(str(out)), **policy) == text  # from the files, no store
    for source in ({}, {"source": ResultSet(str(out))}):  # the student's log came back too, labelled its own
        students = table_text("real_robot", "md", policy="student", **source)
        header = next(line for line in students.splitlines() if line.startswith("| Metric"))
        assert "Dynamics w/ Aux" in header and "Baseline" not in header, students
        assert "Dynamics w/ Aux: 1 policy, 1 log, 60 steps" in students
    assert main(["results", "import", str(out)]) == 0  # idempotent
    assert all("already in the store" in line for line in capsys.readouterr().out.splitlines())
    assert len(c.search_runs([e.experiment_id for e in c.search_experiments()], max_results=100)) == len(points)
    from lab.evaluation.policies import load_policy

    teacher = next(r for r in restored.values() if r.data.tags["idh.config"] == "with_aux"
                   and r.data.tags["idh.kind"] == "teacher")
    load_policy(teacher.info.run_id)  # eval, walk-check and distill load an imported teacher's policy


def test_a_run_imported_elsewhere_and_exported_again_keeps_its_id_in_every_file(exported, lab_env, tmp_path):
    """A new machine: import (new store ids), a robot log made there, export again. Every id in the new folder is
    the first export's: folder names, run.json, the student's teacher tag and policy.json, each log's run id."""
    from lab.evaluation.evaluate import evaluate_run
    from lab.results.export import is_exported
    from lab.results.importer import import_results

    out, points, _ = exported
    ids = {source: store for source, store, _ in import_results(str(out))}
    assert set(ids) == set(points) and not set(ids.values()) & set(points)  # the store's ids are new ones
    c = tracking.client()
    runs = [c.get_run(store) for store in ids.values()]
    teacher = next(r for r in runs if r.data.tags["idh.kind"] == "teacher" and r.data.tags["idh.config"] == "with_aux")
    student = next(r for r in runs if r.data.tags["idh.kind"] == "student")
    source = {v: k for k, v in ids.items()}
    logs = tmp_path / "data" / "logs"
    RL.write(evaluate_run(teacher.info.run_id, 20, progress=False), str(logs / "new_here.parquet"))
    assert RL.read(str(logs / "new_here.parquet")).meta.run_id == teacher.info.run_id  # the store's id here
    assert not is_exported(teacher, str(out), [str(logs)])  # the folder lacks that log: a re-export is due
    assert is_exported(student, str(out), [str(logs)])  # its imported log is listed (found by its exported id)
    again = tmp_path / "again"
    export_results(runs, str(again), logs_dirs=[str(logs)], video=False)
    assert sorted(os.listdir(again / "runs")) == sorted(points)  # the exported ids, not the store's
    tid, sid = source[teacher.info.run_id], source[student.info.run_id]
    record = json.load(open(again / "runs" / sid / "run.json"))
    assert record["run_id"] == sid and record["tags"]["idh.teacher"] == tid and "idh.source_run_id" not in record["tags"]
    policy = json.load(open(again / "runs" / sid / "student" / "policy.json"))
    assert (policy["student_run"], policy["teacher_run"]) == (sid, tid)
    assert RL.read(str(again / "runs" / tid / "logs" / "new_here.parquet")).meta.run_id == tid
    assert is_exported(teacher, str(again), [str(logs)])
    for rid in (tid, sid):  # no machine's path in it: the record and history are the first export's, to the byte
        for name in ("run.json", "metrics.parquet"):
            assert (again / "runs" / rid / name).read_bytes() == (out / "runs" / rid / name).read_bytes(), (rid, name)
    assert "idh.local_dir" not in json.load(open(again / "runs" / tid / "run.json"))["tags"]


def test_the_metric_history_is_written_in_one_order_whatever_order_the_store_returns():
    """Two points of one key at the same step (a metric logged twice at a step) come back from a store in its
    insertion order, which an import does not keep: the exported frame is sorted, so both give the same bytes."""
    from types import SimpleNamespace

    from lab.results.export import _metrics_frame

    points = [SimpleNamespace(step=3, value=v, timestamp=t) for v, t in ((0.5, 20), (0.25, 10), (0.75, 10))]

    def frame(order):
        c = SimpleNamespace(get_metric_history=lambda rid, key: [points[i] for i in order] if key == "a" else points[:1])
        run = SimpleNamespace(info=SimpleNamespace(run_id="r"), data=SimpleNamespace(metrics={"b": 0.0, "a": 0.0}))
        return _metrics_frame(c, run)

    first, second = frame([0, 1, 2]), frame([2, 0, 1])
    assert first.equals(second)
    assert list(first.itertuples(index=False, name=None)) == [("a", 3, 0.25, 10), ("a", 3, 0.5, 20),
                                                             ("a", 3, 0.75, 10), ("b", 3, 0.5, 20)]


def _damaged(exported, tmp_path, how) -> str:
    out = tmp_path / "copy"
    shutil.copytree(exported[0], out)
    rid = sorted(os.listdir(out / "runs"))[0]
    how(out, out / "runs" / rid)
    return str(out)


def _truncate(out, run):
    path = run / "metrics.parquet"
    path.write_bytes(path.read_bytes()[:200])


def _delete(out, run):
    os.remove(run / "run.json")


def _flip(out, run):
    path = run / "metrics.parquet"
    b = bytearray(path.read_bytes())
    b[len(b) // 2] ^= 0xFF
    path.write_bytes(bytes(b))


class _Anything:
    pass


def _pickle_with_its_sha(out, run):
    """A crafted policy.pt (an arbitrary pickled object) with a manifest rewritten to match it."""
    from lab.results.export import write_manifest

    target = next(p for p in (run / "policy.pt", run / "student" / "encoder.pt") if p.exists())
    torch.save(_Anything(), target)  # a torch file whose pickle names a class: code it would import and run
    write_manifest(str(out))


@pytest.mark.parametrize("how, message", [
    (_truncate, "metrics.parquet does not match its sha256"),
    (_delete, "run.json is listed in manifest.json but missing"),
    (_flip, "metrics.parquet does not match its sha256"),
    (_pickle_with_its_sha, "holds more than weights and numbers"),
])
def test_a_damaged_folder_is_refused_with_one_line_and_nothing_imported(exported, lab_env, tmp_path, capsys, how,
                                                                        message):
    folder = _damaged(exported, tmp_path, how)
    assert main(["results", "import", folder]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    c = tracking.client()
    assert c.search_runs([e.experiment_id for e in c.search_experiments()], max_results=10) == []
    assert main(["report", "--table", "rewards", "--from", folder]) == 2  # the reports refuse it the same way
    assert message in capsys.readouterr().err


def test_the_manifest_covers_the_runs_not_a_report_or_an_export_in_progress_beside_them(exported, tmp_path):
    from lab.results.export import write_manifest

    out, _, _ = exported
    folder = tmp_path / "copy"
    shutil.copytree(out, folder)
    (folder / "report").mkdir()
    (folder / "report" / "index.md").write_text("# Report\n")  # `lab report --all --from F --out F/report`
    (folder / "runs" / ".abc-staging").mkdir()
    (folder / "runs" / ".abc-staging" / "run.json").write_text("{}")  # an export's half-written folder
    assert write_manifest(str(folder))["files"] == json.load(open(out / MANIFEST))["files"]
    (folder / "report" / "index.md").write_text("# Report, regenerated\n")
    verify(str(folder))  # a regenerated report leaves the folder's runs as they were


def test_a_folder_without_a_manifest_and_bad_selections_are_one_line(tmp_path, lab_env, capsys):
    assert main(["results", "import", str(tmp_path)]) == 2
    assert "has no manifest.json" in capsys.readouterr().err
    assert main(["results", "export", "--out", str(tmp_path / "r")]) == 2
    assert "give --run ID (one or more), --study NAME or --experiment NAME" in capsys.readouterr().err
    assert main(["results", "export", "--experiment", "nosuch", "--out", str(tmp_path / "r")]) == 2
    assert "no MLflow experiment 'nosuch'" in capsys.readouterr().err


def test_the_encoding_benchmark_measures_each_codec_and_the_lossy_float32(benchmark_script):
    import numpy as np
    import pyarrow as pa

    rs = benchmark_script("results_size")
    rng = np.random.default_rng(0)
    table = pa.table({"time": np.arange(1000) * 0.02, "q": rng.normal(size=1000), "step": np.arange(1000)})
    table = table.replace_schema_metadata({b"idh": b"{}"})
    small = rs.as_float32(table)
    assert [f.type for f in small.schema] == [pa.float32(), pa.float32(), pa.int64()]  # ints kept
    assert small.schema.metadata == {b"idh": b"{}"}  # the robot log's metadata kept
    s = rs.sizes(table)
    assert set(s) == {"snappy", "zstd", "gzip", "zstd_split", "zstd_float32", "zstd_split_float32"}
    # 1000 random float64 values are ~8 kB of entropy: float32 halves what no codec can squeeze
    assert s["zstd_float32"] < s["zstd"] and s["zstd"] > 8000
    # a smooth signal's high bytes repeat: regrouped by significance (BYTE_STREAM_SPLIT) the codec finds them
    smooth = pa.table({"q": np.sin(np.arange(10000) * 0.02)})
    assert rs.sizes(smooth)["zstd_split"] < 0.8 * rs.sizes(smooth)["zstd"]


def test_a_pages_generated_blocks_are_filled_from_a_folder_and_checked_both_ways(exported, tmp_path, lab_main):
    out, _, _ = exported
    page = tmp_path / "RESULTS.md"
    page.write_text("# Results\n\nTyped prose.\n\n<!-- lab report: paper_rewards -->\n<!-- /lab report -->\n")
    report = ["report", "--all", "--from", out, "--out", tmp_path / "bundle", "--last-k", "2", "--no-video",
              "--policy", "teacher"]
    code, _, err = lab_main(*report, "--check-md", page)
    assert code == 1 and "block(s) paper_rewards differ from the report of" in err and err.count("\n") == 1, err
    assert lab_main(*report, "--update-md", page)[0] == 0
    text = page.read_text()
    assert (tmp_path / "bundle" / "paper_rewards.md").read_text() in text and text.startswith("# Results\n\nTyped prose.")
    code, stdout, _ = lab_main(*report, "--check-md", page)
    assert code == 0 and "every generated block equals the report" in stdout
    page.write_text(text.replace("| Action Rate |", "| Action Rate (typed) |"))
    assert lab_main(*report, "--check-md", page)[0] == 1
    code, _, err = lab_main("report", "--table", "rewards", "--from", out, "--check-md", page)
    assert code == 2 and "add --all --out DIR" in err
