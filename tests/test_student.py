"""Student: distillation loss, frozen teacher, a smoke DAgger run, ONNX export parity, sim2sim log."""

from __future__ import annotations

import json
import logging
import os
import re
import tempfile

import numpy as np
import pytest
import torch

from lab.store import tracking
from lab.training.distill import ACTION_MSE, LATENT_MSE, TRACKING_RATIO, distill
from lab.training.export import _ONNX_REGISTRATION_LOGGER, ExportedStudent, export, load_student
from lab.training.heartbeat import Heartbeat
from reports import robot_log as RL
from trainers.errors import UserInputError
from trainers.student.dagger import Dataset, DaggerConfig, History, Student, distillation_loss


# DAgger on the teacher as trained: a smoke distillation without lab distill's default adaptation of the teacher
AS_TRAINED = {"com_reveal_s": 0.0, "adapt_iterations": 0}


def test_distillation_loss_by_hand():
    a, a_hat = torch.tensor([[1.0, 2.0], [0.0, 0.0]]), torch.tensor([[1.0, 0.0], [3.0, 0.0]])
    l, l_hat = torch.tensor([[1.0], [1.0]]), torch.tensor([[0.0], [3.0]])
    loss, m = distillation_loss(a, a_hat, l, l_hat)
    # actions: (4 + 9) / 2 = 6.5; latents: (1 + 4) / 2 = 2.5
    assert m["action_mse"] == pytest.approx(6.5) and m["latent_mse"] == pytest.approx(2.5)
    assert loss.item() == pytest.approx(9.0)
    weighted, _ = distillation_loss(a, a_hat, l, l_hat, latent_weight=0.5)
    assert weighted.item() == pytest.approx(6.5 + 0.5 * 2.5)


def test_beta_falls_linearly_to_zero_and_stays_there():
    cfg = DaggerConfig(beta_start=0.8, beta_iterations=4)
    # beta_i = 0.8 (1 - i/4): 0.8, 0.6, 0.4, 0.2, then 0
    assert [cfg.beta(i) for i in range(6)] == pytest.approx([0.8, 0.6, 0.4, 0.2, 0.0, 0.0])
    assert DaggerConfig(beta_iterations=0).beta(0) == 0.0  # plain on-policy DAgger


@pytest.mark.parametrize("field, value, message", [
    ("beta_start", -0.1, "beta_start must lie in [0, 1]"), ("num_envs", 0, "num_envs must be an integer >= 1"),
    ("learning_rate", 1.0, "learning_rate must lie in (0, 1)"), ("minibatches", 100, "exceeds the samples"),
    ("select_checkpoint", "best", "select_checkpoint must be one of validation, last, got 'best'"),
    ("validation_every", 0, "validation_every must be an integer >= 1"),
    ("protocol_share", 1.5, "protocol_share must lie in [0, 1]"),
    ("history_fill", "noise", "history_fill must be one of repeat, zeros, got 'noise'"),
    ("rl_iterations", 5, "rl_iterations (5) exceeds iterations (4)"), ("rl_iterations", -1, "rl_iterations must be"),
    ("rl_learning_rate", 0.0, "rl_learning_rate must lie in (0, 1)"), ("rl_bc_weight", -1.0, "rl_bc_weight must be >= 0"),
    ("rl_std_scale", 0.0, "rl_std_scale must be > 0"),
    ("com_reveal_s", -1.0, "com_reveal_s must be >= 0"), ("com_reveal_s", True, "com_reveal_s must be >= 0"),
    ("com_reveal_s", 0.0, "adapt_iterations needs com_reveal_s > 0"),  # the default adaptation without its ramp
    ("adapt_envs", 0, "adapt_envs must be an integer >= 1"),
    ("adapt_critic", "critic", "adapt_critic must be one of fresh, teacher"),
    ("average_iterations", -1, "average_iterations must be an integer >= 0"),
    ("select_checkpoint", "validation", "select_checkpoint=validation needs average_iterations=0"),  # the default's 20
])
def test_settings_that_cannot_work_are_refused(field, value, message):
    cfg = DaggerConfig(num_envs=4, steps=4, iterations=4, rl_iterations=4)
    cfg.check()  # the same config with sane values passes
    setattr(cfg, field, value)
    with pytest.raises(UserInputError, match=re.escape(message)):
        cfg.check()


def test_the_dagger_env_is_the_teachers_with_the_students_episodes_and_commands():
    """dagger_env_overrides resolve on a teacher's config: 5-s episodes and a quarter of the robots on the protocol;
    the teacher's own commands and episodes where those settings are 0."""
    from lab.config.presets import resolve
    from lab.training.distill import dagger_env_overrides

    env = resolve("with_aux", "smoke", 0, list(dagger_env_overrides(DaggerConfig(protocol_share=0.25), 7, 1))).env
    assert (env.seed, env.nthread, env.episode_length_s, env.commands.protocol_share) == (7, 1, 5.0, 0.25)
    plain = DaggerConfig(episode_length_s=0.0, com_reveal_s=0.0, adapt_iterations=0)
    teacher = resolve("with_aux", "smoke", 0).env
    env = resolve("with_aux", "smoke", 0, list(dagger_env_overrides(plain, 7))).env
    assert (env.episode_length_s, env.commands.protocol_share) == (teacher.episode_length_s, 0.0)
    assert env.randomization.com_reveal_s == teacher.randomization.com_reveal_s == 0.0
    revealed = resolve("with_aux", "smoke", 0, list(dagger_env_overrides(DaggerConfig(com_reveal_s=2.0), 7))).env
    assert revealed.randomization.com_reveal_s == 2.0


def test_a_window_starts_as_its_first_observation_repeated_or_after_zero_rows():
    obs = torch.arange(1.0, 7.0).reshape(3, 2)  # 3 robots, 2 observation dims
    for fill, expect in (("repeat", [[5.0, 6.0]] * 3), ("zeros", [[0.0, 0.0], [0.0, 0.0], [5.0, 6.0]])):
        h = History(3, 3, 2, fill)
        h.buf[:] = 9.0
        h.reset(torch.tensor([2]), obs)
        assert h.buf[2].tolist() == expect and (h.buf[:2] == 9.0).all()
        h.push(obs + 10)  # the window rolls: the oldest row leaves, the newest comes last
        assert h.buf[2].tolist() == expect[1:] + [[15.0, 16.0]]


def test_dataset_aggregates_the_last_iterations_only():
    data = Dataset(2)
    for i in range(3):
        data.add(torch.full((2, 1), float(i)), torch.full((2,), float(10 * i)))
    h, o = data.all()  # iteration 2 took the ring slot of iteration 0: slot order, not time order
    assert sorted(h.flatten().tolist()) == [1.0, 1.0, 2.0, 2.0] and sorted(o.tolist()) == [10.0, 10.0, 20.0, 20.0]
    assert [x.item() for x in h[:, 0]] == [2.0, 2.0, 1.0, 1.0] and torch.equal(o, 10 * h[:, 0])  # rows stay paired
    first = Dataset(3)
    first.add(torch.ones(2, 1), torch.ones(2))
    assert [len(x) for x in first.all()] == [2, 2]  # before the ring fills: what was added


def test_history_window_starts_over_with_the_episode():
    hist = History(2, 3, 1)
    hist.reset(torch.arange(2), torch.tensor([[1.0], [5.0]]))
    hist.push(torch.tensor([[2.0], [6.0]]))
    hist.reset(torch.tensor([1]), torch.tensor([[0.0], [9.0]]))  # robot 1 fell and respawned
    assert hist.buf[:, :, 0].tolist() == [[1.0, 1.0, 2.0], [9.0, 9.0, 9.0]]


@pytest.mark.parametrize("normalize", [True, False])
def test_encoder_sees_the_history_through_the_teachers_normalizer(smoke_teacher, normalize):
    from lab.evaluation.policies import load_policy
    from trainers.student.dagger import Student

    from rsl_rl.modules.normalization import EmpiricalNormalization

    _, _, _, runner = load_policy(smoke_teacher[0], 1)
    actor = runner.alg.get_policy()
    actor.obs_normalizer = EmpiricalNormalization(42)  # statistics set by hand: mean 2, std 4 in every column
    actor.obs_normalizer._mean.fill_(2.0)
    actor.obs_normalizer._std.fill_(4.0)
    student = Student(actor, 100, normalize_history=normalize)
    h = torch.randn(3, 100, 42) * 4 + 2
    # n(h) = (h - 2) / (4 + eps), every row of the window, eps = 0.01 (rsl-rl's default)
    by_hand = (h - 2.0) / 4.01 if normalize else h
    with torch.no_grad():
        torch.testing.assert_close(student.encode(h), student.encoder(by_hand))
        assert not torch.allclose(student.encoder((h - 2.0) / 4.01), student.encoder(h), atol=1e-3)


@pytest.fixture(scope="module")
def student_run(smoke_teacher):
    run_id, _ = smoke_teacher
    from lab.evaluation.policies import load_policy

    _, _, _, runner = load_policy(run_id, 1)
    before = {k: v.clone() for k, v in runner.alg.get_policy().state_dict().items()}
    sid = distill(run_id, DaggerConfig(**AS_TRAINED, iterations=2, num_envs=4, steps=4, epochs=1, minibatches=2),
                  eval_steps=10, console=False)
    return sid, before


def test_smoke_dagger_run_writes_its_metrics_and_keeps_the_teacher(smoke_teacher, student_run):
    sid, before = student_run
    run = tracking.client().get_run(sid)
    assert run.info.status == "FINISHED" and run.data.tags["idh.teacher"] == smoke_teacher[0]
    assert {ACTION_MSE, LATENT_MSE, TRACKING_RATIO} <= set(run.data.metrics)
    assert run.data.metrics["distill/adaptation_seconds"] == 0.0  # the teacher as trained: no adaptation
    student, _, _ = load_student(sid)
    after = student.teacher.state_dict()
    for k, v in before.items():
        torch.testing.assert_close(after[k], v, rtol=0, atol=0)  # the teacher's weights never change


class _Records(logging.Handler):
    def __init__(self):
        super().__init__()
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


def test_onnx_export_parity_and_no_torque_output(student_run, tmp_path):
    import onnx
    import onnxruntime

    sid, _ = student_run
    # torch's exporter logs "torchvision is not installed. Skipping torchvision::nms" (4 ops) on every export,
    # through the "torch" logger's own stderr handler (torch.onnx does not propagate to the root, so no caplog)
    records, log = _Records(), logging.getLogger(_ONNX_REGISTRATION_LOGGER)
    log.addHandler(records)
    try:
        meta = export(sid, str(tmp_path))
    finally:
        log.removeHandler(records)
    assert not [m for m in records.messages if "torchvision" in m]
    assert meta["history_length"] == 100 and meta["joint_order"][0] == "FL_hip_joint"
    model = onnx.load(str(tmp_path / "policy.onnx"))
    (out,) = model.graph.output
    dims = out.type.tensor_type.shape.dim
    assert out.name == "actions" and dims[0].dim_param and dims[1].dim_value == 12  # any number of robots
    student, _, _ = load_student(sid)
    torch_model = ExportedStudent(student).eval()
    sess = onnxruntime.InferenceSession(str(tmp_path / "policy.onnx"), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(0)
    for robots in (1, 1, 3, 7, 256):
        h = rng.normal(size=(robots, 100, 42)).astype(np.float32)
        with torch.no_grad():
            ref = torch_model(torch.from_numpy(h)).numpy()
        got = sess.run(None, {"obs_history": h})[0]
        assert np.abs(got - ref).max() <= 1e-5
    assert json.loads((tmp_path / "policy.json").read_text())["q_des"].startswith("default_joint_pos")


def test_sim2sim_log_passes_the_schema(smoke_teacher, student_run, tmp_path, monkeypatch):
    from lab.cli import main

    run_id, data = smoke_teacher
    sid, _ = student_run
    export(sid, str(tmp_path / "exp"))
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    assert main(["eval", "--policy", str(tmp_path / "exp" / "policy.onnx"), "--steps", "30", "--out",
                 str(tmp_path / "s2s.parquet")]) == 0
    log = RL.read(str(tmp_path / "s2s.parquet"))
    assert len(log.frame) == 30 and log.meta.run_id == sid and log.meta.source == "sim"
    assert log.meta.policy == "student"  # the teachers' logs say teacher (test_results.py)


def test_bad_teacher_run_is_one_line(smoke_teacher, monkeypatch, capsys):
    from lab.cli import main

    _, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    assert main(["distill", "--teacher", "deadbeef00"]) == 2
    err = capsys.readouterr().err
    assert "no MLflow run 'deadbeef00'" in err and err.count("\n") == 1


def _distill_then_sigterm(run_id: str, data, args: list[str], at_line: str) -> int:
    """`lab distill --teacher run_id ARGS` in a subprocess, SIGTERM'd at the first progress line starting with
    ``at_line``; its exit status."""
    import signal
    import subprocess
    import sys
    import time

    env = {**os.environ, "IDH_DATA_DIR": str(data), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "lab.cli", "distill", "--teacher", run_id, *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 240
    for line in proc.stdout:
        if line.startswith(at_line):
            proc.send_signal(signal.SIGTERM)
            break
        assert time.time() < deadline, f"no progress line {at_line!r}"
    return proc.wait(timeout=60)


@pytest.mark.slow
def test_sigterm_ends_a_distillation_killed(smoke_teacher):
    """`kill PID` in the middle of DAgger exits 128 + 15 and leaves the student's run KILLED, not RUNNING."""
    from lab.store.run_record import TEACHER_TAG

    run_id, data = smoke_teacher
    assert _distill_then_sigterm(run_id, data, ["--iterations", "500", "--envs", "8", "--set", "com_reveal_s=0",
                                                "--set", "adapt_iterations=0"], "distill it    2/") == 143
    c = tracking.client()
    runs = c.search_runs([r.info.experiment_id for r in [c.get_run(run_id)]],
                         filter_string=f"tags.`{TEACHER_TAG}` = '{run_id}' and attributes.status = 'KILLED'")
    assert len(runs) == 1 and runs[0].data.metrics.get(ACTION_MSE) is not None


@pytest.mark.slow
def test_sigterm_in_the_teachers_adaptation_exits_143_and_records_no_student(smoke_teacher):
    """`kill PID` before DAgger, while the teacher adapts (no student run exists yet): exit 128 + 15 as in DAgger,
    not death by the signal (-15), and no run is left behind."""
    from lab.store.run_record import TEACHER_TAG

    run_id, data = smoke_teacher
    c = tracking.client()
    exp = [c.get_run(run_id).info.experiment_id]

    def students() -> int:
        return len(c.search_runs(exp, filter_string=f"tags.`{TEACHER_TAG}` = '{run_id}'"))

    before = students()
    assert _distill_then_sigterm(run_id, data, ["--envs", "8", "--set", "adapt_envs=8", "--set", "adapt_critic_iterations=500",
                                                "--set", "adapt_iterations=1"], "adapt critic it    2/500  ETA ") == 143
    assert students() == before


def test_walk_check_of_an_exported_student_runs_it_from_observations_at_each_seed(smoke_teacher, student_run,
                                                                                 tmp_path, monkeypatch, capsys):
    from lab.cli import main

    from lab.evaluation.falls_rate import describe_fall_times

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    sid, _ = student_run
    export(sid, str(tmp_path / "exp"))
    policy = str(tmp_path / "exp" / "policy.onnx")
    assert main(["walk-check", "--policy", policy, "--seed", "0,1", "--eval-steps", "100", "--gait-envs", "3",
                 "--json"]) == 0
    out, err = capsys.readouterr()
    rows = json.loads(out)
    assert [r["seed"] for r in rows] == [0, 1] and all(r["policy"] == policy for r in rows)
    assert rows[0]["gait"] != rows[1]["gait"]  # other robots at another seed
    # 100 steps = 2 s of +0.6 m/s: one command; a 2-iteration student of a 3-iteration teacher does not walk
    assert [s["cmd_vx"] for s in rows[0]["speed"]] == [0.6] and not any(r["walks"] for r in rows)
    assert err.splitlines()[-4] == f"{policy}: walks at 0 of 2 eval seeds (none of 0,1): does not walk"
    assert err.splitlines()[-3].startswith("footfalls: ") and err.splitlines()[-3].endswith(" at seeds 0, 1: not the "
                                                                                          "paper's trot at every seed")
    # beside the verdict, the two rollouts' falls pooled: 2 seeds x 3 robots x 250 steps x 0.02 s = 0.5 robot-minutes
    falls = sum(r["gait"]["falls"] for r in rows)
    assert [r["gait"]["robot_minutes"] for r in rows] == [3 * 250 * 0.02 / 60] * 2
    assert err.splitlines()[-2].startswith(f"falls pooled over 2 seeds: {falls:.0f} in 0.5 robot-minutes, "
                                           f"{falls / 0.5:.3f} a robot-minute [95%: ")
    # and when they came: every fall's time since its robot's spawn, one per fall
    times = [t for r in rows for t in r["fall_seconds"]]
    assert len(times) == falls and all(0 < t <= 5.0 for t in times)
    assert err.splitlines()[-1] == describe_fall_times(times, 2.0)
    assert main(["walk-check", "--policy", policy, "--run", run_id]) == 2
    assert capsys.readouterr().err.strip().endswith("give --run RUN_ID (a teacher's checkpoints) or "
                                                    "--policy DIR/policy.onnx (an exported student)")


def test_falls_breakdown_rolls_an_exported_student_out_on_the_verdicts_robots(benchmark_script, smoke_teacher,
                                                                              student_run, tmp_path, monkeypatch):
    from lab.evaluation.evaluate import PROTOCOL
    from lab.store.run_record import load_run_config
    from lab.evaluation.walk_check import env_for_check

    fb = benchmark_script("falls_breakdown")
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    export(student_run[0], str(tmp_path / "exp"))
    out = fb.rollout(None, None, seed=0, envs=8, steps=5, commands="protocol",
                     policy_path=str(tmp_path / "exp" / "policy.onnx"))
    verdict_env = env_for_check(load_run_config(run_id)[0], 8, 1, PROTOCOL)  # check_policy's gait env, seed 0
    verdict_env.finish_curriculum()
    ref = fb.draws_of(verdict_env)
    assert all(np.array_equal(out["draws"][k], ref[k]) for k in ref) and out["fell_at"].shape == (8,)


def test_a_fine_tuned_trunk_is_what_the_export_runs_and_the_teacher_stays(smoke_teacher, tmp_path, monkeypatch):
    import onnxruntime

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    sid = distill(run_id, DaggerConfig(**AS_TRAINED, iterations=2, num_envs=4, steps=4, epochs=1, minibatches=2,
                                       train_trunk=True, trunk_learning_rate=1e-2), eval_steps=5, console=False)
    student, _, _ = load_student(sid)
    trunk, teacher = student.trunk.state_dict(), student.teacher.mlp.state_dict()
    assert any(not torch.equal(trunk[k], teacher[k]) for k in teacher)  # the trunk trained...
    from lab.evaluation.policies import load_policy

    fresh = load_policy(run_id, 1)[3].alg.get_policy().mlp.state_dict()
    assert all(torch.equal(teacher[k], fresh[k]) for k in fresh)  # ...the teacher did not
    export(sid, str(tmp_path))
    sess = onnxruntime.InferenceSession(str(tmp_path / "policy.onnx"), providers=["CPUExecutionProvider"])
    h = np.random.default_rng(1).normal(size=(3, 100, 42)).astype(np.float32)
    with torch.no_grad():
        ref = ExportedStudent(student).eval()(torch.from_numpy(h)).numpy()
        frozen = student.teacher_action(torch.from_numpy(h[:, -1]), student.encode(torch.from_numpy(h))).numpy()
    assert np.abs(sess.run(None, {"obs_history": h})[0] - ref).max() <= 1e-5
    assert np.abs(ref - frozen).max() > 1e-4  # the export acts with the fine-tuned trunk, not the teacher's


def test_distill_leaves_no_temporary_folder(smoke_teacher, monkeypatch, tmp_path):
    import tempfile

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # every temporary folder of this process lands here
    distill(run_id, DaggerConfig(**AS_TRAINED, iterations=1, num_envs=2, steps=2, epochs=1, minibatches=1), eval_steps=2,
            console=False)
    assert [p for p in os.listdir(tmp_path) if p.startswith("idh-")] == []


def test_dagger_config_applies_the_settings_then_the_flags():
    from lab.training.distill import dagger_config

    cfg = dagger_config(["iterations=50", "train_trunk=false", "trunk_learning_rate=3e-5"], num_envs=64)
    assert (cfg.iterations, cfg.num_envs, cfg.train_trunk, cfg.trunk_learning_rate) == (50, 64, False, 3e-5)
    assert dagger_config(["iterations=50"], iterations=7).iterations == 7  # the flag wins over --set
    assert dagger_config() == DaggerConfig()
    with pytest.raises(UserInputError, match="--set beta=1: lab distill's settings are iterations"):
        dagger_config(["beta=1"])


def test_a_student_is_validated_from_its_first_due_iteration_every_kth_and_at_the_last():
    from lab.training.student_selection import is_due

    assert [i for i in range(1, 201) if is_due(i, 200, 60, 20)] == [60, 80, 100, 120, 140, 160, 180, 200]
    assert [i for i in range(1, 71) if is_due(i, 70, 60, 20)] == [60, 70]  # the last, off the grid
    assert [i for i in range(1, 3) if is_due(i, 2, 60, 20)] == [2]  # fewer iterations than validation_from


def _teacher_actor(run_id: str):
    from lab.evaluation.policies import load_policy

    return load_policy(run_id, 1)[3].alg.get_policy()


def test_the_first_student_that_walks_is_chosen_else_the_best_score_with_the_fewest_falls(smoke_teacher):
    from lab.store.run_record import load_run_config
    from lab.training.student_selection import StudentSelection

    cfg, _ = load_run_config(smoke_teacher[0])
    cfg.run.validation_robots = 3  # a full score of 3 tracking robots + trots + few falls = 5
    student = Student(_teacher_actor(smoke_teacher[0]), 8)
    sel = StudentSelection(cfg)

    def weights():
        return student.encoder.head[0].bias.clone()

    assert sel.offer(59, 3, student) is False
    with torch.no_grad():
        student.encoder.head[0].bias += 1.0
    at_79 = weights()
    assert sel.offer(79, 4, student, falls=0.05) is False  # the best so far
    with torch.no_grad():
        student.encoder.head[0].bias += 1.0
    assert sel.offer(99, 2, student) is False  # worse: not kept
    iteration, reason = sel.restore(student)
    assert iteration == 79 and ("none walks at seed 100, 3 protocol robots; of the best score (4 of 5) the fewest "
                                "falls, the latest of a tie") in reason
    torch.testing.assert_close(weights(), at_79, rtol=0, atol=0)  # the chosen student's weights are back
    assert sel.offer(119, 4, student, falls=0.05) is False  # a tie of score and falls: the later one
    assert sel.restore(student)[0] == 119
    assert sel.offer(129, 4, student, falls=0.28) is False  # the same score, more falls: not kept
    assert sel.restore(student)[0] == 119
    assert sel.offer(139, 4, student, falls=0.0) is False  # the same score, fewer falls: kept
    assert sel.restore(student)[0] == 139
    assert sel.offer(159, 5, student) is True  # walks: DAgger stops here
    assert sel.restore(student) == (159, "validation: the first DAgger iteration that walks at seed 100, 3 protocol robots")


def test_a_validated_distillation_logs_each_due_score_and_tags_its_choice(smoke_teacher, capsys):
    run_id, _ = smoke_teacher
    small = dict(**AS_TRAINED, iterations=3, num_envs=4, steps=4, epochs=1, minibatches=2, average_iterations=0)
    sid = distill(run_id, DaggerConfig(**small, select_checkpoint="validation", validation_from=2, validation_every=5),
                  eval_steps=5, console=False, heartbeat=Heartbeat("trial 1 seed 4: ", 2))
    # a sweep's student stage (no console): the heartbeat's lines only, iteration 2 (every 2nd) and 3 (the last),
    # and each validation's
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[4:7] for line in lines] == [["distill", "it", "2/3"], ["validation:", "it", "2"],
                                                     ["distill", "it", "3/3"], ["validation:", "it", "3"]]
    assert all(line.startswith("trial 1 seed 4: ") for line in lines)
    c = tracking.client()
    scores = c.get_metric_history(sid, "validation/score")
    assert sorted(m.step for m in scores) == [1, 2]  # after iterations 2 (validation_from) and 3 (the last)
    tags = c.get_run(sid).data.tags
    best = max(scores, key=lambda m: (m.value, m.step))
    assert tags["idh.selected_iteration"] == str(best.step + 1) and tags["idh.selected_by"].startswith("validation: ")
    last = distill(run_id, DaggerConfig(**small), eval_steps=5, console=False,
                   tags={"idh.study": "s"})  # a study's tags from the student run's creation
    assert c.get_run(last).data.tags["idh.study"] == "s"
    assert c.get_metric_history(last, "validation/score") == []
    zeros = distill(run_id, DaggerConfig(**small, history_fill="zeros"), eval_steps=5, console=False)
    assert load_student(zeros)[0].history_fill == "zeros" and load_student(last)[0].history_fill == "repeat"
    assert (c.get_run(last).data.tags["idh.selected_iteration"], c.get_run(last).data.tags["idh.selected_by"]) == ("3", "last")


@pytest.mark.parametrize("fill", ["repeat", "zeros"])
def test_validation_runs_the_student_as_the_verdict_runs_its_onnx_export(smoke_teacher, student_run, tmp_path,
                                                                         monkeypatch, fill):
    """The same robots, the same steps: the torch student of validation and its ONNX export act alike, windows
    started over at each robot's spawn and after its falls (smoke episodes end every 15 steps), either way a
    window can start (policy.json's history_fill, as `lab export` writes it for a student distilled so)."""
    from lab.evaluation.evaluate import onnx_student
    from lab.evaluation.walk_check import env_for_check
    from lab.store.run_record import load_run_config
    from lab.training.student_selection import student_policy_for

    run_id, data = smoke_teacher
    sid, _ = student_run
    export(sid, str(tmp_path))
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    cfg, _ = load_run_config(run_id)
    student, _, _ = load_student(sid)
    meta = json.loads((tmp_path / "policy.json").read_text())
    assert meta["history_fill"] == student.history_fill == "repeat"  # the fixture's student: the default
    student.history_fill = meta["history_fill"] = fill
    (tmp_path / "policy.json").write_text(json.dumps(meta))
    _, _, onnx_for = onnx_student(str(tmp_path / "policy.onnx"))
    env = env_for_check(cfg, 3, 0)
    torch_act, onnx_act = student_policy_for(student)(env), onnx_for(env)
    obs = env.get_observations()
    for _ in range(40):
        a, b = torch_act(obs), onnx_act(obs)
        assert (a - b).abs().max() <= 1e-5
        obs, _, _, _ = env.step(a)


def test_the_validation_gait_rollout_takes_the_teachers_robots_or_the_set_count(smoke_teacher, monkeypatch):
    import lab.training.student_selection as SS
    from lab.store.run_record import load_run_config

    cfg, _ = load_run_config(smoke_teacher[0])
    seen = []

    def fake_check(cfg_, policy_for, seed, eval_steps, gait_envs, gait_steps, protocol_robots):
        seen.append((seed, gait_envs, protocol_robots))
        return {"robots_tracking": protocol_robots, "trots": True, "few_falls": False}

    monkeypatch.setattr(SS, "check_policy", fake_check)
    student = Student(_teacher_actor(smoke_teacher[0]), 8)
    assert SS.validate_student(student, cfg)["score"] == cfg.run.validation_robots + 1
    SS.validate_student(student, cfg, gait_envs=768)
    assert seen == [(cfg.run.validation_seed, cfg.run.gait_eval_envs, cfg.run.validation_robots),
                    (cfg.run.validation_seed, 768, cfg.run.validation_robots)]


def test_gae_by_hand():
    """gamma 0.9, lambda 0.8, rewards 1, values 0.5, V after the last step 0.5: delta = 1 + 0.45 - 0.5 = 0.95 at
    both steps, A_1 = 0.95, A_0 = 0.95 + 0.72 * 0.95 = 1.634; a robot done at step 0 has delta_0 = 1 - 0.5 = 0.5
    and nothing of step 1 in A_0."""
    from trainers.student.finetune import gae

    rewards, values = torch.ones(2, 2), torch.full((2, 2), 0.5)
    dones = torch.tensor([[False, True], [False, False]])
    adv, ret = gae(rewards, values, dones, torch.full((2,), 0.5), 0.9, 0.8)
    torch.testing.assert_close(adv, torch.tensor([[1.634, 0.5], [0.95, 0.95]]))
    torch.testing.assert_close(ret, adv + 0.5)


def test_clipped_surrogate_and_log_prob_by_hand():
    """rho = 1.5 clipped at 1 + 0.2 for A = +1 (-1.2), not for A = -1 (the pessimistic -1.5 side: +1.5); log N at
    its mean is -sum(log sigma) - A/2 log(2 pi)."""
    import math

    from trainers.student.finetune import clipped_surrogate, gaussian_log_prob

    old, new = torch.zeros(1), torch.full((1,), math.log(1.5))
    assert clipped_surrogate(new, old, torch.ones(1), 0.2).item() == pytest.approx(-1.2)
    assert clipped_surrogate(new, old, -torch.ones(1), 0.2).item() == pytest.approx(1.5)
    std = torch.tensor([0.5, 2.0])
    assert gaussian_log_prob(torch.zeros(1, 2), torch.zeros(1, 2), std).item() == pytest.approx(-math.log(2 * math.pi))
    a, mu = torch.tensor([[1.0, -1.0]]), torch.tensor([[0.0, 1.0]])
    ref = torch.distributions.Normal(mu, std).log_prob(a).sum(-1)
    torch.testing.assert_close(gaussian_log_prob(a, mu, std), ref)


def test_ppo_fine_tuning_runs_the_last_iterations_and_keeps_the_teacher(smoke_teacher, monkeypatch):
    """rl_iterations=2 of 3: iteration 0 is DAgger, 1 and 2 PPO (their rl metrics logged at steps 1, 2 only);
    the student's trunk moves, the teacher's actor does not."""
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    from lab.evaluation.policies import load_policy

    _, _, _, runner = load_policy(run_id, 1)
    before = {k: v.clone() for k, v in runner.alg.get_policy().state_dict().items()}
    sid = distill(run_id, DaggerConfig(**AS_TRAINED, iterations=3, num_envs=4, steps=4, epochs=1, minibatches=2,
                                       train_trunk=True, rl_iterations=2, rl_learning_rate=1e-2), eval_steps=5, console=False)
    c = tracking.client()
    assert c.get_run(sid).info.status == "FINISHED"
    steps = [m.step for m in c.get_metric_history(sid, "distill/rl_reward")]
    assert sorted(steps) == [1, 2] and len(c.get_metric_history(sid, ACTION_MSE)) == 3
    value_loss = [m.value for m in c.get_metric_history(sid, "distill/rl_value_loss")]
    assert all(np.isfinite(value_loss)) and min(value_loss) >= 0
    student, _, _ = load_student(sid)
    trunk, teacher = student.trunk.state_dict(), student.teacher.state_dict()
    assert any(not torch.equal(trunk[k], before["mlp." + k]) for k in trunk)
    for k, v in before.items():
        torch.testing.assert_close(teacher[k], v, rtol=0, atol=0)


def test_an_adapted_teacher_is_what_the_student_imitates_and_exports_and_the_teacher_run_stays(smoke_teacher,
                                                                                             monkeypatch):
    """adapt_iterations=2 under com_reveal_s: the teacher's actor trains 2 PPO iterations (after 1 of its fresh critic)
    before DAgger and its trunk moves; the student's trunk (not fine-tuned here) is the adapted one, saved with the encoder, and student/adapted_teacher.pt is a policy file of
    that actor; the teacher run's own checkpoint is untouched."""
    from lab.evaluation.policies import load_policy
    from trainers.ppo.runner import POLICY_FORMAT

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    before = {k: v.clone() for k, v in load_policy(run_id, 1)[3].alg.get_policy().state_dict().items()}
    sid = distill(run_id, DaggerConfig(iterations=1, num_envs=4, steps=4, epochs=1, minibatches=2, com_reveal_s=1.0,
                                       adapt_iterations=2, adapt_critic_iterations=1, adapt_envs=4, train_trunk=False),
                  eval_steps=5, console=False)
    c = tracking.client()
    with tempfile.TemporaryDirectory() as tmp:
        adapted = torch.load(c.download_artifacts(sid, "student/adapted_teacher.pt", tmp), weights_only=True)
        encoder = torch.load(c.download_artifacts(sid, "student/encoder.pt", tmp), weights_only=True)
    assert adapted["format"] == POLICY_FORMAT and adapted["teacher_run"] == run_id
    actor = adapted["actor_state_dict"]
    assert set(actor) == set(before)
    assert any(not torch.equal(actor[k], before[k]) for k in before if k.startswith("mlp."))  # the trunk trained
    student, _, _ = load_student(sid)
    for k, v in student.trunk.state_dict().items():  # the export acts with the adapted trunk
        torch.testing.assert_close(v, actor["mlp." + k], rtol=0, atol=0)
        torch.testing.assert_close(encoder["trunk_state_dict"][k], v, rtol=0, atol=0)
    fresh = load_policy(run_id, 1)[3].alg.get_policy().state_dict()
    for k, v in before.items():
        torch.testing.assert_close(fresh[k], v, rtol=0, atol=0)


def test_a_frozen_normalizer_keeps_its_statistics_and_a_fresh_one_learns():
    """freeze_normalizers (adapt_teacher's): an EmpiricalNormalization that has seen [0, 2] (mean 1) keeps mean 1
    after a batch of 10s; one left alone moves to (0 + 2 + 10 + 10) / 4 = 5.5."""
    from lab.training.distill import freeze_normalizers
    from trainers.rsl_adapter import EmpiricalNormalization

    frozen, free = EmpiricalNormalization(1), EmpiricalNormalization(1)
    for norm in (frozen, free):
        norm.train()
        norm.update(torch.tensor([[0.0], [2.0]]))
    freeze_normalizers(torch.nn.Sequential(frozen))
    for norm in (frozen, free):
        norm.update(torch.tensor([[10.0], [10.0]]))
    assert frozen.mean.item() == pytest.approx(1.0) and free.mean.item() == pytest.approx(5.5)


def test_the_critics_warm_up_leaves_the_actor_and_the_ppo_resumes_at_the_teachers_learning_rate(smoke_teacher,
                                                                                               monkeypatch):
    """adapt_teacher with adapt_iterations=0: 2 iterations of the fresh critic alone leave every actor weight as the
    checkpoint's; the actor's PPO starts from the teacher's logged train/learning_rate at its checkpoint iteration
    (a step it has no record of: the config's rate)."""
    from lab.evaluation.policies import load_policy
    from lab.training.distill import _teacher_learning_rate, adapt_teacher
    from trainers.names import LEARNING_RATE

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    before = load_policy(run_id, 1)[3].alg.get_policy().state_dict()
    _, adapted = adapt_teacher(run_id, DaggerConfig(com_reveal_s=1.0, adapt_iterations=0, adapt_critic_iterations=2,
                                                    adapt_envs=4), 0, 0)
    for k, v in before.items():
        torch.testing.assert_close(adapted["actor_state_dict"][k], v, rtol=0, atol=0)
    history = tracking.client().get_metric_history(run_id, LEARNING_RATE)
    last = max(history, key=lambda m: m.step)
    assert _teacher_learning_rate(run_id, last.step, 0.5) == last.value != 0.5
    assert _teacher_learning_rate(run_id, last.step + 1000, 0.5) == 0.5


def test_the_critic_only_update_ends_where_ppos_full_update_with_the_actor_frozen_does(smoke_teacher, monkeypatch):
    """IDHPPO.critic_only (the critic's warm-up): two adaptation iterations of a frozen actor, once through
    rsl-rl's full update and once through the critic alone, from the same runner state and RNG seed, end with the
    same critic weights, Adam state and torch generator, bit for bit (the second rollout samples its actions from
    that generator, so a draw missed in the first update would change every later number). With the actor's
    parameters trainable the critic-only update refuses to run."""
    from lab.training.distill import adaptation_runner

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    cfg = DaggerConfig(com_reveal_s=1.0, adapt_envs=4)
    ends = []
    for critic_only in (False, True):
        runner, _ = adaptation_runner(run_id, cfg, 0, 0)
        alg = runner.alg
        alg.get_policy().requires_grad_(False)
        alg.schedule, alg.critic_only = "fixed", critic_only
        torch.manual_seed(123)
        runner.learn(2, init_at_random_ep_len=True)
        ends.append((alg._raw_critic.state_dict(), alg.optimizer.state_dict()["state"], torch.get_rng_state()))
    (critic_a, adam_a, rng_a), (critic_b, adam_b, rng_b) = ends
    for k, v in critic_a.items():
        torch.testing.assert_close(critic_b[k], v, rtol=0, atol=0)
    assert adam_a.keys() == adam_b.keys() and len(adam_a) == len(list(alg._raw_critic.parameters()))  # the critic's alone
    for i, state in adam_a.items():
        for k, v in state.items():
            torch.testing.assert_close(adam_b[i][k], v, rtol=0, atol=0)
    assert torch.equal(rng_a, rng_b)

    alg.get_policy().requires_grad_(True)
    with pytest.raises(ValueError, match="critic_only needs a frozen actor"):
        alg._update_critic()


def test_the_adaptation_starts_from_the_teachers_own_critic_or_a_fresh_one(smoke_teacher, monkeypatch, tmp_path):
    """adaptation_runner: adapt_critic=teacher loads the checkpoint's critic weights and Adam's learning rate as a
    resumed training does, fresh makes a new critic; a checkpoint without a critic (a committed run's policy file)
    is one line for teacher and works for fresh. adapt_teacher then trains from the loaded critic (no warm-up)."""
    import dataclasses

    import lab.training.distill as distill_module
    from lab.evaluation.policies import checkpoint_path
    from lab.store.run_record import load_run_config
    from trainers.ppo.runner import read_checkpoint

    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    path = checkpoint_path(run_id, load_run_config(run_id)[1])
    saved = read_checkpoint(path)
    cfg = DaggerConfig(com_reveal_s=1.0, adapt_envs=4, adapt_critic="teacher", adapt_critic_iterations=0,
                       adapt_iterations=1)
    runner, iteration = distill_module.adaptation_runner(run_id, cfg, 0, 0)
    assert iteration == saved["iter"]
    for k, v in saved["critic_state_dict"].items():
        torch.testing.assert_close(runner.alg._raw_critic.state_dict()[k], v, rtol=0, atol=0)
    assert runner.alg.learning_rate == saved["optimizer_state_dict"]["param_groups"][0]["lr"]
    fresh, _ = distill_module.adaptation_runner(run_id, dataclasses.replace(cfg, adapt_critic="fresh"), 0, 0)
    assert not all(torch.equal(fresh.alg._raw_critic.state_dict()[k], v) for k, v in saved["critic_state_dict"].items())
    _, adapted = distill_module.adapt_teacher(run_id, cfg, 0, 0)  # one PPO iteration of actor and loaded critic
    assert not all(torch.equal(adapted["actor_state_dict"][k], v) for k, v in saved["actor_state_dict"].items())

    policy_file = tmp_path / "policy.pt"  # what a committed run holds: the actor and the iteration alone
    torch.save({"actor_state_dict": saved["actor_state_dict"], "iter": saved["iter"]}, policy_file)
    monkeypatch.setattr(distill_module, "checkpoint_path", lambda run, local: str(policy_file))
    with pytest.raises(UserInputError, match=r"adapt_critic=teacher: run \w+'s checkpoint holds its actor alone .*"
                                             r"use adapt_critic=fresh"):
        distill_module.adaptation_runner(run_id, cfg, 0, 0)
    assert distill_module.adaptation_runner(run_id, dataclasses.replace(cfg, adapt_critic="fresh"), 0, 0)[1] == saved["iter"]


def test_the_distillation_benchmark_times_its_phases_and_judges_the_bound_both_ways(smoke_teacher, benchmark_script,
                                                                                   monkeypatch, capsys):
    bench = benchmark_script("bench_distill")
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    tiny = ["--iterations", "1", "--set", "num_envs=4", "--set", "steps=4", "--set", "epochs=1", "--set", "minibatches=2",
            "--set", "adapt_envs=3", "--set", "adapt_critic_iterations=1", "--set", "adapt_iterations=1"]
    assert bench.main(["--teacher", run_id, *tiny, "--threads", "1", "--target-min", "60"]) == 0
    row = json.loads(capsys.readouterr().out)
    assert row["within"] and row["iterations"] == 1 and row["adapt_iterations"] == 2 and row["threads"] == 1
    assert row["adaptation"] == "made" and row["adaptation_run"]  # adapt_envs=3: no other test's stored key
    # the two phases lie within the whole (rounded to 0.01 min each)
    assert 0 <= row["adaptation_min"] and 0 < row["run_min"] and row["adaptation_min"] + row["run_min"] <= row["minutes"] + 0.02
    adapted = tracking.client().get_run(row["student"]).data.metrics["distill/adaptation_seconds"]
    assert 0 < adapted <= row["adaptation_min"] * 60 + 0.6  # recorded on the run, within the benchmark's reading
    assert bench.main(["--teacher", run_id, *tiny, "--threads", "1", "--target-min", "0.0001"]) == 1
    again = json.loads(capsys.readouterr().out)
    assert not again["within"] and again["adaptation"] == "stored" and again["adaptation_run"] == row["adaptation_run"]
    assert tracking.client().get_run(again["student"]).data.metrics["distill/adaptation_seconds"] == 0
    assert bench.main(["--teacher", "deadbeef00"]) == 2
    err = capsys.readouterr().err
    assert "no MLflow run 'deadbeef00'" in err and err.count("\n") == 1


def test_the_distillation_breakdown_times_each_part_once_per_call_and_puts_the_code_back(smoke_teacher,
                                                                                        benchmark_script, monkeypatch,
                                                                                        capsys):
    bench = benchmark_script("distill_breakdown")
    run_id, data = smoke_teacher
    monkeypatch.setenv("IDH_DATA_DIR", str(data))
    originals = (bench.IDHPPO.update, bench.dagger.collect, bench.dagger.fit, bench.distill_module.adapt_teacher)
    tiny = ["--set", "num_envs=4", "--set", "steps=4", "--set", "epochs=1", "--set", "minibatches=2",
            "--set", "adapt_envs=4", "--set", "average_iterations=0"]
    assert bench.main(["--teacher", run_id, "--iterations", "3", "--adapt", "2", *tiny]) == 0
    row = json.loads(capsys.readouterr().out)
    # one adaptation of 2 critic + 2 teacher PPO updates, then 3 DAgger iterations of one collection and one fit each
    assert row["calls"] == {"adaptation": 1, "update_critic_phase": 2, "update_teacher_phase": 2, "collect": 3, "fit": 3}
    assert row["adapt_iterations"] == 4 and row["fit_minibatches_per_it"] == 2 and row["fit_minibatch"] == 8  # 4 x 4 / 2
    assert 0 < row["adaptation_s"] <= row["total_s"] and row["adapt_rest_s_per_it"] >= 0
    assert set(row["tcn_fwd_bwd_s_per_minibatch"]) == {"onednn", "no_onednn", "conv1d_onednn"}
    assert min(row["tcn_fwd_bwd_s_per_minibatch"].values()) > 0
    assert (bench.IDHPPO.update, bench.dagger.collect, bench.dagger.fit, bench.distill_module.adapt_teacher) == originals
    assert bench.main(["--teacher", "deadbeef00"]) == 2
    err = capsys.readouterr().err
    assert "no MLflow run 'deadbeef00'" in err and err.count("\n") == 1


def test_the_weight_average_is_the_mean_of_the_iterates_added_by_hand():
    from trainers.student.averaging import WeightAverage

    m = torch.nn.Linear(1, 1)
    avg = WeightAverage([m])
    avg.apply()  # nothing added: the weights stay
    for w in (1.0, 2.0, 6.0):  # iterates 1, 2, 6: mean 3; biases 0, 1, 2: mean 1
        with torch.no_grad():
            m.weight.fill_(w), m.bias.fill_(w / 2 - 0.5 if w < 6 else 2.0)
        avg.add()
    avg.apply()
    assert float(m.weight) == 3.0 and float(m.bias) == pytest.approx((0.0 + 0.5 + 2.0) / 3)


def test_an_averaged_student_is_the_mean_of_its_last_iterations_or_of_all_when_fewer(smoke_teacher, monkeypatch):
    import lab.training.distill as D

    run_id, _ = smoke_teacher
    seen = []
    step = D.dagger_iteration

    def recording(student, *args):  # the encoder's weights after each iteration
        out = step(student, *args)
        seen.append({k: v.clone() for k, v in student.encoder.state_dict().items()})
        return out

    monkeypatch.setattr(D, "dagger_iteration", recording)
    sid = distill(run_id, DaggerConfig(**AS_TRAINED, iterations=3, num_envs=4, steps=4, epochs=1, minibatches=2,
                                       average_iterations=2), eval_steps=5, console=False)
    student, _, _ = load_student(sid)
    for k, v in student.encoder.state_dict().items():  # the mean of iterations 2 and 3, not 3 alone
        torch.testing.assert_close(v, (seen[1][k] + seen[2][k]) / 2)
    assert not torch.equal(seen[2]["head.0.weight"], seen[1]["head.0.weight"])  # the two differ: the mean is new
    assert tracking.client().get_run(sid).data.tags["idh.selected_by"] == "the mean of iterations 2-3"
    with tempfile.TemporaryDirectory() as tmp:  # the last iteration's weights beside the mean, as encoder.pt holds them
        last = torch.load(tracking.client().download_artifacts(sid, "student/last_iterate.pt", tmp), weights_only=True)
    for k, v in last["state_dict"].items():
        torch.testing.assert_close(v, seen[2][k], rtol=0, atol=0)
    assert last["history"] == 100 and "trunk_state_dict" in last
    DaggerConfig(average_iterations=0, select_checkpoint="validation").check()  # validated: one iteration's student
    every = distill(run_id, DaggerConfig(**AS_TRAINED, iterations=2, num_envs=4, steps=4, epochs=1, minibatches=2,
                                         average_iterations=20), eval_steps=5, console=False)  # fewer than 20: both
    assert tracking.client().get_run(every).data.tags["idh.selected_by"] == "the mean of iterations 1-2"
