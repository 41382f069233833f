"""Bad input is one line naming the problem and the fix (exit 2), before any work, with nothing written: each
finding of a hostile user's probe as a case refused beside a case accepted."""

from __future__ import annotations

import glob
import json
import os
import shutil

import numpy as np
import pandas as pd
import pytest

from lab.store.paths import PROJECT_ROOT
from tests.test_import_log import _unitree_csv

SHIPPED = glob.glob(str(PROJECT_ROOT / "lab" / "pretrained" / "with_aux" / "runs" / "*" / "student" / "policy.onnx"))[0]


def _one_line(code, err, needle):
    assert code == 2 and needle in err and err.count("\n") == 1, err


@pytest.fixture()
def student(tmp_path):
    """A copy of the shipped with_aux student's export: (policy.onnx path, its policy.json as a dict)."""
    folder = tmp_path / "student"
    folder.mkdir()
    for name in ("policy.onnx", "policy.json", "policy.onnx.data"):
        src = os.path.join(os.path.dirname(SHIPPED), name)
        if os.path.isfile(src):
            shutil.copy(src, folder / name)
    return folder / "policy.onnx", json.load(open(folder / "policy.json"))


def test_the_shipped_students_contract_is_accepted(student):
    from lab.evaluation.evaluate import _onnx_session, read_policy_meta

    meta = read_policy_meta(str(student[0]))
    sess = _onnx_session(str(student[0]), meta)
    assert list(sess.get_inputs()[0].shape[1:]) == [meta["history_length"], 42]


def _edit(student, **changes):
    path, meta = student
    meta = {**meta, **changes}
    for k in [k for k, v in changes.items() if v is None]:
        del meta[k]
    (path.parent / "policy.json").write_text(json.dumps(meta))
    return path


@pytest.mark.parametrize("change, needle", [
    ({"teacher_run": None}, "policy.json has no teacher_run (str)"),
    ({"history_length": 50}, "its graph takes obs_history"),
    ({"history_length": "100"}, "policy.json has no history_length (int)"),
    ({"observation_layout": [["dof_pos", 12], ["dof_vel", 12], ["projected_gravity", 3], ["actions", 12],
                             ["commands", 3], ["extra", 3]]}, "is not this env's"),
])
def test_a_policy_json_that_does_not_fit_its_graph_or_the_env_is_one_line(student, lab_main, tmp_path, change,
                                                                         needle):
    path = _edit(student, **change)
    _one_line(*lab_main("eval", "--policy", path, "--steps", "10", "--out", tmp_path / "x.parquet")[::2], needle)
    assert not (tmp_path / "x.parquet").exists()


def test_a_policy_json_that_is_not_json_and_an_onnx_that_is_text_are_one_line(student, lab_main, tmp_path):
    path = student[0]
    (path.parent / "policy.json").write_text("{not json")
    _one_line(*lab_main("walk-check", "--policy", path)[::2], "policy.json is not readable JSON")
    _edit(student)
    path.write_text("this is a text file, not a graph\n")
    _one_line(*lab_main("walk-check", "--policy", path)[::2], "is not an ONNX model onnxruntime can load")


def test_eval_out_that_cannot_be_written_is_refused_before_the_rollout(student, lab_main, tmp_path):
    for out, needle in (("/proc/x.parquet", "cannot write in /proc"), (tmp_path / "no" / "x.parquet", "does not exist"),
                        (tmp_path, "use a .parquet or .csv")):
        _one_line(*lab_main("eval", "--policy", student[0], "--steps", "10", "--out", out)[::2], needle)
    (tmp_path / "d.parquet").mkdir()
    _one_line(*lab_main("eval", "--policy", student[0], "--out", tmp_path / "d.parquet")[::2], "is a folder")


@pytest.mark.parametrize("args, needle", [
    (["--workers", "0"], "--workers must be >= 1"), (["--workers", "-1"], "--workers must be >= 1"),
    (["--trials", "0"], "--trials must be >= 1"), (["--trials", "-3"], "--trials must be >= 1"),
    (["--storage", "postgresql://u:pw@127.0.0.1:notaport/db"], "is not a valid URL"),
    (["--storage", "postgresql://u:pw@[::1/db"], "is not a valid URL"),
])
def test_sweep_counts_and_storage_urls_are_checked_before_anything_starts(lab_main, args, needle):
    code, out, err = lab_main("sweep", "--study", "dyn_coeffs", *args)
    _one_line(code, err, needle)
    assert "pw" not in err  # a password never reaches the terminal


def test_an_unreachable_tracking_server_is_one_line_at_once(lab_main, monkeypatch):
    import time

    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://127.0.0.1:9")  # the discard port: nothing listens here
    t = time.monotonic()
    _one_line(*lab_main("runs")[::2], "no tracking server answers at 127.0.0.1:9")
    assert time.monotonic() - t < 30  # MLflow's own retries take ~2 minutes
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://127.0.0.1:abc")
    _one_line(*lab_main("runs")[::2], "is not a URL")


def test_import_log_refuses_values_the_logs_float32_cannot_hold(tmp_path, lab_main):
    src = tmp_path / "go2.csv"
    _unitree_csv(src)
    assert lab_main("import-log", src, "--config", "with_aux", "--out", tmp_path / "ok.parquet")[0] == 0
    frame = pd.read_csv(src)
    frame["q_3"] = np.r_[frame["q_3"].to_numpy()[:5], 1e308, frame["q_3"].to_numpy()[6:]]
    frame.to_csv(src, index=False)
    out = tmp_path / "huge.parquet"
    _one_line(*lab_main("import-log", src, "--config", "with_aux", "--out", out)[::2], "overflows the log's float32")
    assert not out.exists()
