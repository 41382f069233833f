"""Smoke trainings end to end: MLflow contents, resume after a kill, `lab runs`, bad input."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from lab.store import tracking
from lab.config.presets import resolve
from lab.training.heartbeat import Heartbeat
from lab.training.train import train
from trainers.names import DYNAMICS_TERM, REWARD_TERMS, episode_sum_key


@pytest.fixture()
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("IDH_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    return tmp_path / "data"


@pytest.mark.parametrize("config", ["baseline", "no_aux", "with_aux"])
def test_smoke_training_writes_every_term_and_loss(store, config, capsys):
    mirrored = config == "with_aux"  # one of the three trains with the mirror augmentation (ID-head label too)
    run_id = train(resolve(config, "smoke", 0, ["ppo.symmetry_augmentation=true"] if mirrored else []))
    c = tracking.client()
    run = c.get_run(run_id)
    assert run.info.status == "FINISHED"
    keys = set(run.data.metrics)
    for term in REWARD_TERMS:
        assert episode_sum_key(term) in keys, term
    for loss in ("loss/surrogate", "loss/value", "loss/entropy", "train/mean_reward", "perf/env_steps_per_s",
                 "perf/collection_s", "perf/learning_s", "gait/stance_speed_m_s", "gait/FL_contact_fraction"):
        assert loss in keys, loss
    has_head = config != "baseline"
    assert (episode_sum_key(DYNAMICS_TERM) in keys) == has_head
    assert ("dynamics/torque_prediction_error" in keys) == has_head
    assert ("loss/dynamics" in keys) == has_head
    assert ("loss/symmetry" in keys) == mirrored
    if config == "no_aux":
        assert run.data.metrics["loss/dynamics"] == 0.0  # alpha_dyn = 0
    if has_head:
        assert run.data.metrics[episode_sum_key(DYNAMICS_TERM)] < 0  # w_dyn < 0
    tags = run.data.tags
    assert tags["idh.config"] == config and tags["idh.seed"] == "0" and tags["idh.profile"] == "smoke"
    assert len(tags["idh.config_hash"]) == 12 and tags["idh.git_sha"]
    assert run.data.params["idh.alpha_dyn"] == str(resolve(config, "smoke").idh.alpha_dyn)
    arts = {a.path for a in c.list_artifacts(run_id)} | {a.path for a in c.list_artifacts(run_id, "config")}
    assert {"config/resolved.json", "config/versions.json", "checkpoints", "actuator"} <= arts
    steps = [m.step for m in c.get_metric_history(run_id, "perf/env_steps_per_s")]
    assert steps == [0, 1, 2]
    assert str(store) in run.info.artifact_uri  # artifacts under the data dir, not the cwd
    out = capsys.readouterr().out
    assert "it     3/3" in out and "ETA" in out
    assert "selected checkpoint: model_2.pt (iteration 3; last)" in out  # the smoke profile keeps the last
    assert "walk-check: it    3  seed 0  " in out and "walk-check: it    3  seed 2  " in out  # the verdict
    assert out.splitlines()[-1] == "walks at evaluation seeds none of 0,1,2: does not walk"
    assert tags["idh.walks"] == "no" and run.data.metrics["walk/seeds_walked"] == 0


def test_stop_at_tracking_ends_the_run_at_the_first_iteration_that_reaches_it(store):
    """Smoke episodes last 0.3 s and start at random lengths, so iteration 0 already ends episodes; every
    tracking reward is > 0, so a threshold of 1e-6 is reached there and the 3-iteration run stops after it."""
    from lab.tools.bench_learn import time_to_tracking

    run_id = train(resolve("baseline", "smoke", 0, ["run.stop_at_tracking=1e-6"]), console=False)
    c = tracking.client()
    run = c.get_run(run_id)
    assert run.info.status == "FINISHED" and run.data.tags["idh.stopped_at_tracking"] == "1"
    assert [m.step for m in c.get_metric_history(run_id, "perf/env_steps_per_s")] == [0]
    assert [m.step for m in c.get_metric_history(run_id, "gait/stance_slip_m_s")] == [0]
    assert {a.path for a in c.list_artifacts(run_id, "checkpoints")} == {"checkpoints/model_0.pt"}
    assert time_to_tracking(run_id, 1e-6)["reached"]["iteration"] == 1


def test_a_heartbeat_is_due_every_kth_iteration_and_at_the_last():
    beat = Heartbeat("trial 0 seed 1: ", 20)
    assert [i for i in range(200) if beat.due(i, 200)] == [19, 39, 59, 79, 99, 119, 139, 159, 179, 199]
    assert [i for i in range(50) if beat.due(i, 50)] == [19, 39, 49]  # 50 is no multiple of 20: the last too
    with pytest.raises(ValueError, match="every must be >= 1, got 0"):
        Heartbeat("x", 0)


def test_a_training_without_its_console_says_only_its_heartbeat_lines(store, capsys):
    """A sweep's training (console=False): rsl-rl's report and the per-iteration console are swallowed; a
    heartbeat every 2nd iteration of the smoke profile's 3 gives the run's start, iterations 2 and 3 (the last),
    each line prefixed."""
    run_id = train(resolve("baseline", "smoke", 0), console=False, heartbeat=Heartbeat("trial 7 seed 0: ", 2))
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[:6] for line in lines] == [["trial", "7", "seed", "0:", "run", run_id],
                                                    ["trial", "7", "seed", "0:", "it", "2/3"],
                                                    ["trial", "7", "seed", "0:", "it", "3/3"]]


def _lab(args, env, **kw):
    return subprocess.Popen([sys.executable, "-m", "lab.cli", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, **kw)


def _signal_at(proc, progress: str, sig) -> str | None:
    """Read a `lab train` subprocess's output, send ``sig`` once a line starts with ``progress``, wait for
    the exit; return the run id it printed."""
    run_id, deadline = None, time.time() + 240
    for line in proc.stdout:
        if line.startswith("run "):
            run_id = line.split()[1]
        if line.startswith(progress):
            proc.send_signal(sig)
            break
        assert time.time() < deadline
    proc.wait(timeout=60)
    return run_id


@pytest.mark.slow
def test_resume_after_kill_gives_a_continuous_history(store, monkeypatch, capsys):
    env = {**os.environ, "IDH_DATA_DIR": str(store), "PYTHONUNBUFFERED": "1"}
    curricula = ["--set", "env.curriculum.dr_scale_start=0", "--set", "env.curriculum.dr_iterations=[2,12]",
                 "--set", "env.curriculum.assist_kp=10", "--set", "env.curriculum.assist_iterations=[0,10]",
                 "--set", "env.curriculum.command_scale_start=0.5", "--set", "env.curriculum.command_scale_step=0.1",
                 "--set", "env.curriculum.command_threshold=0"]
    proc = _lab(["train", "--config", "with_aux", "--profile", "smoke", "--set", "run.iterations=14",
                 "--set", "run.save_interval=2", "--set", "run.gait_eval_steps=0", *curricula], env)
    run_id = _signal_at(proc, "it     7/14", signal.SIGKILL)
    assert run_id and proc.returncode == -signal.SIGKILL
    c = tracking.client()
    logged = [m.step for m in c.get_metric_history(run_id, "perf/env_steps_per_s")]
    assert logged and max(logged) < 13
    from lab.cli import main  # the kill needs a real process; the resume and the listing do not

    monkeypatch.setenv("IDH_DATA_DIR", str(store))
    capsys.readouterr()
    assert main(["train", "--resume", run_id]) == 0
    assert "resuming at iteration" in capsys.readouterr().out
    for key in ("perf/env_steps_per_s", "loss/surrogate", "loss/dynamics"):
        steps = sorted(m.step for m in c.get_metric_history(run_id, key))
        assert steps == list(range(14)), (key, steps)
    assert c.get_run(run_id).info.status == "FINISHED"
    # the curricula continue where they stood: dr_scale (i - 2) / 10 from iteration 2 to 12, kp_a 10 (1 - i / 10),
    # and the command scale 0.5 + 0.1 i (threshold 0: every iteration with an ended episode grows it; the
    # smoke profile's 0.3-s episodes end in every iteration), capped at 1
    def history(key):
        return [m.value for m in sorted(c.get_metric_history(run_id, key), key=lambda m: m.step)]
    iterations = np.arange(14)
    np.testing.assert_allclose(history("curriculum/dr_scale"), np.clip((iterations - 2) / 10, 0, 1), atol=1e-6)
    np.testing.assert_allclose(history("curriculum/assist_kp"), np.clip(10 * (1 - iterations / 10), 0, None), atol=1e-5)
    np.testing.assert_allclose(history("curriculum/command_scale"), np.minimum(1.0, 0.5 + 0.1 * iterations), atol=1e-6)
    assert main(["runs"]) == 0
    listing = capsys.readouterr().out
    assert run_id in listing and "FINISHED" in listing
    row = next(line for line in listing.splitlines() if run_id in line)
    assert "with_aux" in row and "smoke" in row and " 14 " in row


@pytest.mark.slow
def test_sigterm_marks_the_run_killed(store):
    """`kill PID` (SIGTERM, what a batch scheduler sends) exits with 128 + 15 and leaves the run KILLED."""
    env = {**os.environ, "IDH_DATA_DIR": str(store), "PYTHONUNBUFFERED": "1"}
    proc = _lab(["train", "--profile", "smoke", "--set", "run.iterations=500", "--set", "run.gait_eval_steps=0"], env)
    run_id = _signal_at(proc, "it     2/500", signal.SIGTERM)
    assert run_id and proc.returncode == 143
    assert tracking.client().get_run(run_id).info.status == "KILLED"


@pytest.mark.parametrize("args, needle", [
    (["train", "--config", "with_aux", "--set", "idh.alpha_dyn=-1"], "alpha_dyn must be >= 0"),
    (["train", "--config", "no_aux", "--set", "idh.w_dyn=0.5"], "w_dyn must be <= 0"),
    (["train", "--config", "fancy"], "unknown configuration 'fancy'"),
    (["train", "--profile", "gpu"], "unknown profile 'gpu'"),
    (["train", "--set", "ppo.lr=1"], "unknown config key 'ppo.lr'"),
    (["train", "--set", "ppo.learning_rate=fast"], "expected float"),
    (["train", "--resume", "0123456789abcdef"], "no MLflow run"),
])
def test_bad_training_input_is_one_line(store, monkeypatch, capsys, args, needle):
    from lab.cli import main

    monkeypatch.setenv("IDH_DATA_DIR", str(store))
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and needle in err and err.count("\n") == 1, err
    assert not (store / "runs").exists() or not any((store / "runs").iterdir())


@pytest.mark.parametrize("setting", ["ppo.learning_rate=1e30", "idh.w_dyn=-1e30"])
def test_diverged_training_stops_with_one_line_and_a_failed_run(store, capsys, setting):
    from lab.cli import main  # in this process; a real process exits 3 the same way (test_sweep's diverging study)

    assert main(["train", "--profile", "smoke", "--set", setting, "--set", "run.iterations=5"]) == 3
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "diverged" in err and err.count("\n") == 1, err
    run = tracking.client().search_runs([tracking.experiment_id("idh-smoke")])[0]
    assert run.info.status == "FAILED"


def test_an_error_after_the_run_exists_ends_it_failed_with_the_reason(store, monkeypatch, capsys):
    import lab.training.train as T
    from trainers.errors import UserInputError

    def broken_env(cfg):  # what a fault while building the env looks like, once the run exists
        raise UserInputError("the env could not be built: a stand-in fault\nsecond line")

    monkeypatch.setattr(T, "GO2Env", broken_env)
    with pytest.raises(UserInputError, match="a stand-in fault"):
        train(resolve("with_aux", "smoke", 0), console=False)
    from lab.cli import main

    monkeypatch.undo()  # the real env again, for the commands below
    monkeypatch.setenv("IDH_DATA_DIR", str(store))
    run = tracking.client().search_runs([tracking.experiment_id("idh-smoke")])[0]
    assert run.info.status == "FAILED"
    assert run.data.tags["idh.failure"] == "the env could not be built: a stand-in fault"  # its first line
    capsys.readouterr()
    assert main(["train", "--resume", run.info.run_id]) == 2
    assert "no readable checkpoint" in capsys.readouterr().err
    assert main(["eval", "--run", run.info.run_id, "--steps", "10", "--out", str(store / "x.parquet")]) == 2
    err = capsys.readouterr().err
    assert "is FAILED, not FINISHED" in err and "--allow-unfinished" in err and not (store / "x.parquet").exists()


def test_resuming_a_finished_run_is_a_no_op(store):
    run_id = train(resolve("baseline", "smoke", 0, ["run.iterations=1", "run.gait_eval_steps=0"]), console=False)
    c = tracking.client()
    before = len(c.get_metric_history(run_id, "perf/env_steps_per_s"))
    assert train(resume=run_id, console=False) == run_id
    assert c.get_run(run_id).info.status == "FINISHED"
    assert len(c.get_metric_history(run_id, "perf/env_steps_per_s")) == before
