"""Kills at each phase of a checkpoint save, and a torn last checkpoint: resume keeps a gapless history."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from lab.store import tracking
from trainers.ppo.runner import FAULT_ENV

KEYS = ("perf/env_steps_per_s", "loss/surrogate", "reward/clipped_fraction")  # logged every iteration


@pytest.fixture()
def env(lab_env):
    return lab_env


def lab(args, env):
    return subprocess.run([sys.executable, "-m", "lab.cli", *args], env=env, capture_output=True, text=True, timeout=300)


def resume(run_id, capsys):
    """`lab train --resume RUN_ID` in this process (the kill needs a real one; the resume does not): (code, out, err)."""
    from lab.cli import main

    capsys.readouterr()
    code = main(["train", "--resume", run_id])
    out = capsys.readouterr()
    return code, out.out, out.err


def run_id_of(stdout: str) -> str:
    return next(line.split()[1] for line in stdout.splitlines() if line.startswith("run "))


def steps(run_id, key):
    return sorted(m.step for m in tracking.client().get_metric_history(run_id, key))


TRAIN = ["train", "--profile", "smoke", "--set", "run.iterations=8", "--set", "run.save_interval=2",
         "--set", "run.gait_eval_steps=0"]


@pytest.mark.slow
@pytest.mark.parametrize("phase", ["metrics_flushed", "checkpoint_renamed"])
def test_a_kill_at_each_phase_of_a_save_leaves_every_iteration_logged_once(env, capsys, phase):
    # iteration 4 is saved: killed after its metrics are flushed (checkpoint 2 is the last in place) or after
    # checkpoint 4 is renamed into place (before its upload); with the rename first and the flush second (the
    # old order) a kill between them lost every key's step 4
    killed = lab(TRAIN, {**env, FAULT_ENV: f"{phase}@4"})
    assert killed.returncode == -signal.SIGKILL, killed.stdout[-1500:] + killed.stderr[-1500:]
    run_id = run_id_of(killed.stdout)
    for key in KEYS:
        assert steps(run_id, key) == list(range(5)), (key, steps(run_id, key))
    code, out, err = resume(run_id, capsys)
    assert code == 0, out[-2000:] + err[-2000:]
    start = 3 if phase == "metrics_flushed" else 5
    assert f"resuming at iteration {start + 1}" in out
    for key in KEYS:
        assert steps(run_id, key) == list(range(8)), (key, steps(run_id, key))  # no gap, no step twice
    assert tracking.client().get_run(run_id).info.status == "FINISHED"


@pytest.mark.slow
def test_a_torn_last_checkpoint_resumes_from_the_previous_good_one(env, tmp_path, capsys):
    killed = lab(TRAIN, {**env, FAULT_ENV: "checkpoint_renamed@6"})
    assert killed.returncode == -signal.SIGKILL
    run_id = run_id_of(killed.stdout)
    folder = tmp_path / "data" / "runs" / run_id
    last = folder / "model_6.pt"
    last.write_bytes(last.read_bytes()[:1000])  # truncated, as by a full disk or a bad copy
    code, out, err = resume(run_id, capsys)
    assert code == 0, out[-2000:] + err[-2000:]
    assert ("skipping 1 checkpoint(s) that cannot be read (model_6.pt); resuming from the previous good "
            "checkpoint model_4.pt") in out
    assert "resuming at iteration 6" in out
    for key in KEYS:
        assert steps(run_id, key) == list(range(8)), (key, steps(run_id, key))
    assert tracking.client().get_run(run_id).info.status == "FINISHED"


@pytest.mark.slow
def test_every_local_checkpoint_torn_resumes_from_the_intact_artifact_copy(env, tmp_path, capsys):
    # killed after model_2.pt was renamed into place, before its upload: model_0.pt is among the artifacts
    killed = lab(TRAIN, {**env, FAULT_ENV: "checkpoint_renamed@2"})
    run_id = run_id_of(killed.stdout)
    torn = sorted((tmp_path / "data" / "runs" / run_id).glob("model_*.pt"))
    assert [p.name for p in torn] == ["model_0.pt", "model_2.pt"]
    for p in torn:
        p.write_bytes(b"torn")
    code, out, err = resume(run_id, capsys)
    assert code == 0, out[-2000:] + err[-2000:]
    assert ("skipping 2 checkpoint(s) that cannot be read (model_2.pt, model_0.pt); resuming from the artifact "
            "copy model_0.pt") in out
    assert out.count("skipping") == 1 and "resuming at iteration 2" in out
    for key in KEYS:
        assert steps(run_id, key) == list(range(8)), (key, steps(run_id, key))


@pytest.mark.slow
def test_a_run_with_no_readable_checkpoint_fails_cleanly_and_keeps_its_status(env, tmp_path, capsys):
    killed = lab(TRAIN, {**env, FAULT_ENV: "checkpoint_renamed@0"})  # model_0.pt in place, never uploaded
    run_id = run_id_of(killed.stdout)
    torn = sorted((tmp_path / "data" / "runs" / run_id).glob("model_*.pt"))
    assert [p.name for p in torn] == ["model_0.pt"]
    for p in torn:
        p.write_bytes(b"torn")
    before = tracking.client().get_run(run_id).info.status
    code, _, err = resume(run_id, capsys)
    assert code == 2 and "has no readable checkpoint" in err and err.count("\n") == 1, err
    assert tracking.client().get_run(run_id).info.status == before  # not flipped to RUNNING for good
