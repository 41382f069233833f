"""Test setup: telemetry off, HOME-writing caches inside a temp dir, torch on one thread."""

from __future__ import annotations

import os
import tempfile

_HOME = tempfile.mkdtemp(prefix="idh-test-home-")
os.environ["HOME"] = _HOME
os.environ["MLFLOW_DISABLE_TELEMETRY"] = "true"
os.environ["RERUN_ANALYTICS"] = "false"
os.environ.setdefault("IDH_DATA_DIR", os.path.join(_HOME, "data"))

import torch  # noqa: E402

torch.set_num_threads(1)

import pytest  # noqa: E402


def _load_benchmark(name: str):
    """benchmarks/<name>.py as a module (the scripts are not a package)."""
    import importlib.util

    path = os.path.join(os.path.dirname(__file__), "..", "benchmarks", f"{name}.py")
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture()
def benchmark_script():
    """Loads a benchmark script by name: ``benchmark_script("env_trajectory")``."""
    return _load_benchmark


@pytest.fixture(scope="session")
def smoke_teacher(tmp_path_factory):
    """A finished with_aux training at the smoke profile in its own data dir, one per test process (shared by
    every module: tests add runs to its store, never change its run): (run_id, data dir)."""
    from lab.config.presets import resolve
    from lab.training.train import train

    data = tmp_path_factory.mktemp("smoke_teacher") / "data"
    old = os.environ.get("IDH_DATA_DIR")
    os.environ["IDH_DATA_DIR"] = str(data)
    run_id = train(resolve("with_aux", "smoke", 0), console=False)
    yield run_id, data
    os.environ["IDH_DATA_DIR"] = old if old is not None else os.path.join(_HOME, "data")


@pytest.fixture()
def lab_env(tmp_path, monkeypatch):
    """A fresh data dir under tmp_path for this process and its `lab` subprocesses: the env dict to pass them."""
    monkeypatch.setenv("IDH_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    return {**os.environ, "IDH_DATA_DIR": str(tmp_path / "data"), "PYTHONUNBUFFERED": "1"}


@pytest.fixture()
def lab_main(lab_env, capsys):
    """``lab_main(*args)``: `lab ARGS` in this process (``lab.cli.main``) on lab_env's fresh data dir; returns
    (exit code, stdout, stderr). A `lab` subprocess spends 4-8 s on imports here, so error paths run in-process;
    ``test_cli.py`` keeps one real process to show the exit status and the single stderr line."""
    from lab.cli import main

    def run(*args):
        code = main([str(a) for a in args])
        captured = capsys.readouterr()
        return code, captured.out, captured.err

    return run


@pytest.fixture(scope="session")
def smoke_store(tmp_path_factory):
    """Smoke trainings of the three configurations and a 60-step robot log of each, made in-process
    (six CLI subprocesses cost ~25 s of imports here); the tests then read them through the CLI."""
    from lab.config.presets import resolve
    from lab.evaluation.evaluate import evaluate_run
    from lab.training.train import train
    from reports.robot_log import write

    data = tmp_path_factory.mktemp("report") / "data"  # one store for every module that reads it
    old = os.environ.get("IDH_DATA_DIR")
    os.environ["IDH_DATA_DIR"] = str(data)
    try:
        for config in ("baseline", "no_aux", "with_aux"):
            rid = train(resolve(config, "smoke", 0), console=False)
            (data / "logs").mkdir(parents=True, exist_ok=True)
            write(evaluate_run(rid, 60, progress=False), str(data / "logs" / f"{config}.parquet"))
    finally:
        if old is None:
            os.environ.pop("IDH_DATA_DIR")
        else:
            os.environ["IDH_DATA_DIR"] = old
    return data, {**os.environ, "IDH_DATA_DIR": str(data)}
