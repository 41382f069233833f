"""The `lab` commands of the training core, run as subprocesses the way a researcher runs them."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from trainers.actuator.net import load_net


def lab(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "lab.cli", *args], capture_output=True, text=True, timeout=timeout)


def test_env_check_prints_dims_mass_and_height(lab_main):
    code, out, err = lab_main("env", "check", "--envs", "4")
    assert code == 0, err
    assert "policy 42, privileged 79, critic 121" in out
    assert "total mass         15.2064 kg" in out
    height = float(out.split("mean base height")[1].split("m")[0])
    assert 0.15 < height < 0.35


def test_env_check_json_on_rough_terrain(lab_main):
    code, out, err = lab_main("env", "check", "--envs", "4", "--terrain", "rough", "--json")
    assert code == 0, err
    info = json.loads(out)
    assert info["terrain"] == "rough" and info["obs_dim"] == 42 and info["nmesh"] == 0
    assert info["total_mass_kg"] == pytest.approx(15.2064, abs=1e-3)


def test_bench_env_last_line_is_json_with_the_documented_keys(lab_main):
    code, out, err = lab_main("bench", "env", "--envs", "16", "--seconds", "1", "--json")
    assert code == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    for key in ("raw_physics_env_steps_per_s", "env_steps_per_s", "ratio", "peak_rss_mb", "num_envs",
                "terrain", "threads"):
        assert key in result
    assert result["num_envs"] == 16 and 0 < result["ratio"] <= 1.5 and result["env_steps_per_s"] > 0


def test_actuator_generate_then_fit(tmp_path, lab_main):
    log, net = tmp_path / "plant.parquet", tmp_path / "net.pt"
    code, out, err = lab_main("actuator", "generate", "--out", log, "--seconds", "8", "--envs", "6", "--seed", "3")
    assert code == 0, err
    assert "wrote 9600 rows" in out  # 8 s x 200 Hz x 6 robots
    code, out, err = lab_main("actuator", "fit", "--log", log, "--out", net, "--epochs", "4")
    assert code == 0, err
    r2 = [float(line.split()[-1]) for line in out.splitlines() if line.endswith(tuple("0123456789"))
          and "_joint" in line]
    assert len(r2) == 12 and min(r2) > 0.9
    meta = load_net(str(net)).meta
    assert meta["source_log"] == "plant.parquet" and len(meta["source_sha256"]) == 64 and meta["rate_hz"] == pytest.approx(200.0)


@pytest.mark.parametrize("args, needle", [
    (("actuator", "fit", "--log", "/no/such.parquet", "--out", "/tmp/x.pt"), "does not exist"),
    (("actuator", "generate", "--out", "/tmp/log.txt"), ".parquet or .csv"),
    (("walk-check", "--run", "anything", "--every", "0"), "--every and --gait-envs must be >= 1"),
    (("walk-check", "--run", "anything", "--protocol-robots", "-1"), "--protocol-robots >= 0"),
    (("walk-check", "--run", "no-such-run"), "no MLflow run 'no-such-run'"),
    (("walk-check", "--run", "anything", "--seed", "0,x"), "--seed takes integers separated by commas"),
    (("walk-check", "--run", "anything", "--seed", "1,1"), "--seed lists a seed twice"),
    (("bench", "learn", "--runs", "anything", "--eval-seeds", "0,a"), "--eval-seeds takes integers separated by commas"),
    (("bench", "learn", "--runs", "anything", "--protocol-robots", "-2"), "--protocol-robots >= 0"),
    (("replay", "--check", "/no/such.rrd"), "no such file"),
    (("replay", "--check", "/no/such.rrd", "--run", "abc"), "--check reads a recording: give it alone"),
])
def test_bad_actuator_input_is_one_line(lab_main, args, needle):
    code, _, err = lab_main(*args)
    assert code == 2
    assert err.count("\n") == 1 and needle in err and err.startswith("error: ")


def test_a_real_lab_process_exits_2_with_one_stderr_line_on_bad_input():
    # the in-process error tests call lab.cli.main; this one shows what a shell sees
    proc = lab("walk-check", "--run", "anything", "--seed", "1,1")
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == "error: --seed lists a seed twice: '1,1'\n", proc.stderr


NO_CUDA = pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="this machine has a CUDA device")


@pytest.mark.parametrize("args, needle", [
    pytest.param(("--device", "cuda"), "run.device=cuda: this torch sees no CUDA device", marks=NO_CUDA),
    pytest.param(("--set", "env.backend=warp", "--set", "env.warp.device=cuda:1"),
                 "env.warp.device=cuda:1: this torch sees no CUDA device", marks=NO_CUDA),
    (("--device", "mps"), "run.device 'mps': only cpu and cuda[:N] are supported"),
    (("--device", "gpu0"), "run.device 'gpu0' is not a device name; use cpu, cuda or cuda:N"),
])
def test_a_device_the_machine_lacks_is_one_line_before_any_run(lab_main, args, needle, tmp_path):
    # refused while resolving the config: no MLflow store or run folder is made
    code, _, err = lab_main("train", "--config", "baseline", "--profile", "smoke", *args)
    assert code == 2
    assert err.count("\n") == 1 and needle in err and err.startswith("error: ")
    assert not (tmp_path / "data").exists()


def test_resume_refuses_a_new_device(lab_main):
    code, _, err = lab_main("train", "--resume", "abc", "--device", "cpu")
    assert code == 2 and "drop --set/--robot-xml/--device" in err


@pytest.mark.parametrize("argv, message", [
    (["bench", "env", "--seconds", "0"], "--seconds must be a positive number of seconds"),
    (["bench", "env", "--seconds", "nan"], "--seconds must be a positive number of seconds"),
    (["bench", "env", "--device", "cuda"], "the batch backend steps MuJoCo on the CPU"),
    (["distill", "--teacher", "x", "--iterations", "0"], "distill iterations must be an integer >= 1, got 0"),
    (["distill", "--teacher", "x", "--set", "beta_start=1.5"], "distill beta_start must lie in [0, 1]"),
    (["distill", "--teacher", "x", "--set", "learning_rate=0"], "distill learning_rate must lie in (0, 1)"),
    (["distill", "--teacher", "x", "--set", "buffer_iterations=0"], "distill buffer_iterations must be an integer >= 1"),
    (["distill", "--teacher", "x", "--set", "beta=1"], "--set beta=1: lab distill's settings are iterations, num_envs"),
    (["distill", "--teacher", "x", "--threads", "-1"], "--threads must be >= 0"),
    (["adapt", "--teacher", "x", "--set", "adapt_iterations=0"], "there is no adaptation to make"),
    (["adapt", "--teacher", "x", "--set", "adapt_envs=0"], "distill adapt_envs must be an integer >= 1, got 0"),
    (["adapt", "--teacher", "x", "--threads", "-1"], "--threads must be >= 0"),
    (["adapt", "--teacher", "nosuchrun"], "no MLflow run 'nosuchrun'"),
    (["report", "--table", "rewards", "--last-k", "0"], "--last-k must be >= 1"),
])
def test_values_that_cannot_work_are_one_line_in_process(argv, message, lab_env, capsys):
    from lab.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_export_refuses_a_crafted_student_encoder_in_one_line(smoke_teacher, monkeypatch, capsys, tmp_path):
    import torch

    from lab.store import tracking
    from lab.cli import main

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    c = tracking.client()
    crafted = c.create_run(c.get_run(run_id).info.experiment_id,
                           tags={"idh.kind": "student", "idh.teacher": run_id}).info.run_id
    path = tmp_path / "encoder.pt"
    torch.save(tmp_path, path)  # a pickled PosixPath: a class weights_only refuses to build
    c.log_artifact(crafted, str(path), "student")
    assert main(["export", "--run", crafted, "--out", str(tmp_path / "exp")]) == 2
    err = capsys.readouterr().err
    assert "student encoder" in err and "holds more than weights and numbers" in err and err.count("\n") == 1
    assert not (tmp_path / "exp").exists()


def test_the_cli_names_the_configurations_and_profiles_of_their_tables():
    from lab.cli import build_parser
    from lab.config.presets import CONFIGURATIONS, PROFILES

    train = build_parser()._subparsers._group_actions[0].choices["train"]
    helps = {a.dest: a.help for a in train._actions}
    assert helps["config"].split(" | ") == list(CONFIGURATIONS)
    assert helps["profile"].split(" (")[0].split(" | ") == list(PROFILES)
