"""Sweeps on tiny smoke studies: parallel workers, PostgreSQL, kill -9 of workers and parents, resume, the paper grid."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid

import pytest

from lab.sweep import driver as S
from lab.store import tracking

def _postgres_up(host: str = "127.0.0.1", port: int = 5432) -> bool:
    import socket

    try:
        with socket.create_connection((host, port), timeout=1.0):
            return True
    except OSError:
        return False


POSTGRES = pytest.param("postgresql://root@127.0.0.1:5432/test", marks=pytest.mark.skipif(
    not _postgres_up(), reason="PostgreSQL is not running on 127.0.0.1:5432 (CI's machine has it)"))

# grace_s: a live worker whose heartbeat lapses longer than this is declared dead and its trial re-run;
# with 3 s a fully loaded CI box (tests beside a training) once lapsed, and a 4th trial trained beside
# the original. 12 s (6 beats) keeps the killed-worker tests short and a live worker alive.
FAULT_TABLES = """
[objective]
baseline_tracking = 0.0
last_k = 2
[pruner]
kind = "none"
[fault]
heartbeat_s = 2
grace_s = 12
max_retry = 3
"""
TINY = """
name = "{name}"
base_config = "with_aux"
profile = "smoke"
seeds = [0, 1]
overrides = {overrides}
trials = {trials}
kind = "search"
sampler = "random"
[space]
alpha_dyn = [1e-5, 1e-2]
w_dyn = [-1e-1, -1e-4]
""" + FAULT_TABLES
# where the scheduler, not the training, is under test: each seed a stand-in run of SECONDS (lab/sweep/stand_in.py)
STAND_IN = """
[trainer]
kind = "stand_in"
seconds = {seconds}
"""


@pytest.fixture()
def env(lab_env):
    return lab_env


def study_file(tmp_path, trials=2, name=None, overrides=(), stand_in_s=None):
    name = name or f"tiny_{uuid.uuid4().hex[:8]}"
    path = tmp_path / f"{name}.toml"
    text = TINY.format(name=name, trials=trials, overrides=list(overrides)).replace("'", '"')
    path.write_text(text + ("" if stand_in_s is None else STAND_IN.format(seconds=stand_in_s)))
    return name, str(path)


def finished_children(study, stand_in=False):
    """The study's FINISHED seed runs: its trainings, or (``stand_in``) its stand-in runs in their own experiment."""
    c = tracking.client()
    exp = c.get_experiment_by_name("idh-smoke-stand-in" if stand_in else "idh-smoke")
    if exp is None:  # the sweep has not created it yet
        return []
    kind = "stand_in" if stand_in else "teacher"
    runs = c.search_runs([exp.experiment_id], f"tags.`idh.study` = '{study}' and tags.`idh.kind` = '{kind}'",
                         max_results=1000)
    return [r for r in runs if r.info.status == "FINISHED"]


def trial_states(study, storage=None):
    """`lab sweep status --json` of ``study``, in this process (a `lab` process costs 4-8 s of imports)."""
    import contextlib
    import io
    import json

    from lab.cli import main

    args = ["sweep", "status", "--study", study_path_of[study], "--json"] + (["--storage", storage] if storage else [])
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(args) == 0
    return json.loads(out.getvalue())


study_path_of: dict[str, str] = {}


def check_exactly_once(study, n_trials, seeds=(0, 1), stand_in=False):
    kids = finished_children(study, stand_in)
    keys = [(r.data.tags["idh.params_hash"], r.data.tags["idh.seed"]) for r in kids]
    assert len(keys) == len(set(keys)) == n_trials * len(seeds), keys
    for r in kids:
        assert r.data.tags["mlflow.parentRunId"] and r.data.tags["idh.trial"]
    return kids


# the journal storage's two workers: the paper grid below (two workers) and the kill tests
@pytest.mark.slow
@pytest.mark.parametrize("storage", [POSTGRES])
def test_two_workers_finish_n_trials_without_duplicates(tmp_path, lab_main, storage):
    name, path = study_file(tmp_path, trials=3, stand_in_s=1)
    study_path_of[name] = path
    code, out, err = lab_main("sweep", "--study", path, "--workers", "2", *(["--storage", storage] if storage else []))
    assert code == 0, out[-2000:] + err[-2000:]
    s = trial_states(name, storage)
    complete = [t for t in s["trials"] if t["state"] == "COMPLETE"]
    assert len(complete) == 3 and all(t["seeds_done"] == [0, 1] for t in complete)
    assert s["best"] is not None
    check_exactly_once(name, 3, stand_in=True)
    c = tracking.client()
    exp = c.get_experiment_by_name("idh-smoke-stand-in")
    parents = c.search_runs([exp.experiment_id], f"tags.`idh.study` = '{name}' and tags.`idh.kind` = 'trial'")
    assert len(parents) == 3 and all("idh.param.w_dyn" in r.data.tags for r in parents)


def _children_of(pid):
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    return [int(x) for x in out]


@pytest.mark.slow
def test_killed_worker_trial_is_retried_and_every_seed_trains_once(tmp_path, env):
    # 4-s stand-in seeds keep the second seed of trial 0 running while the test (polling every 0.2 s) notices
    # the first one finished; with ~1-s seeds CI once killed the worker between trials, so nothing went stale
    name, path = study_file(tmp_path, trials=2, stand_in_s=4)
    study_path_of[name] = path
    parent = subprocess.Popen([sys.executable, "-m", "lab.cli", "sweep", "--study", path, "--workers", "1"], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 300
    killed = False
    while time.time() < deadline and not killed:  # kill the worker once the first seed of a trial is done
        time.sleep(0.2)
        if len(finished_children(name, stand_in=True)) >= 1:
            for pid in _children_of(parent.pid):
                os.kill(pid, signal.SIGKILL)
                killed = True
    assert killed
    assert len(finished_children(name, stand_in=True)) == 1, "the worker finished its trial before the kill"
    parent.wait(timeout=600)
    assert parent.returncode == 0, parent.stdout.read()[-3000:]
    s = trial_states(name)
    states = [t["state"] for t in s["trials"]]
    assert states.count("COMPLETE") == 2 and "FAIL" in states  # the stale trial failed, its retry completed
    check_exactly_once(name, 2, stand_in=True)


@pytest.mark.slow
def test_paper_study_creates_exactly_15_trainings(tmp_path, lab_main):
    from lab.store.paths import PROJECT_ROOT

    paper = tmp_path / "paper.toml"  # the shipped grid, each seed a stand-in: the schedule is under test
    paper.write_text((PROJECT_ROOT / "studies" / "paper.toml").read_text() + STAND_IN.format(seconds=0.5))
    study_path_of["paper"] = str(paper)
    code, _, err = lab_main("sweep", "--study", paper, "--profile", "smoke", "--workers", "2")
    assert code == 0, err[-3000:]
    kids = finished_children("paper", stand_in=True)
    assert len(kids) == 15
    pairs = {(k.data.tags["idh.config"], k.data.tags["idh.seed"]) for k in kids}
    assert pairs == {(c, str(s)) for c in ("baseline", "no_aux", "with_aux") for s in range(5)}
    assert lab_main("sweep", "--study", paper, "--profile", "smoke")[0] == 0
    assert len(finished_children("paper", stand_in=True)) == 15  # once each, none twice


def test_stand_in_seeds_score_by_their_distance_from_with_aux_and_stay_out_of_the_trainings(tmp_path, env, capsys):
    from lab.cli import main

    grid = tmp_path / "two_points.toml"
    grid.write_text('name = "two_points"\nbase_config = "with_aux"\nprofile = "smoke"\nseeds = [0, 1]\nkind = "grid"\n'
                    'points = ["no_aux", "with_aux"]\n' + FAULT_TABLES + STAND_IN.format(seconds=0))
    assert main(["sweep", "--study", str(grid), "--json"]) == 0
    import json

    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    value = {t["params"]["config"]: t["value"] for t in s["trials"]}
    # score = -d - 0.001 * 3 terms * seed, averaged over seeds 0 and 1: -d - 0.0015. with_aux sits at the optimum
    # (d = 0); no_aux (alpha 0 -> 1e-6, w -5e-4): d = log10(3e-4 / 1e-6) + log10(1e-2 / 5e-4) = 2.4771 + 1.3010
    assert value["with_aux"] == pytest.approx(-0.0015, abs=1e-9)
    assert value["no_aux"] == pytest.approx(-3.7781 - 0.0015, abs=1e-4)
    assert len(finished_children("two_points", stand_in=True)) == 4
    assert finished_children("two_points") == [] and tracking.client().get_experiment_by_name("idh-smoke") is None


@pytest.mark.slow
def test_a_grid_reuses_a_finished_run_of_the_same_setup_and_trains_the_rest(tmp_path, env, capfd):
    from lab.cli import main
    from lab.config.presets import resolve
    from lab.training.train import train

    grid = tmp_path / "one_point.toml"
    grid.write_text('name = "one_point"\nbase_config = "with_aux"\nprofile = "smoke"\nseeds = [0, 1]\nkind = "grid"\n'
                    'points = ["with_aux"]\n' + FAULT_TABLES)
    study_path_of["one_point"] = str(grid)
    same = ["run.gait_eval_steps=0", "run.iterations=2"]
    made = train(resolve("with_aux", "smoke", 0, same), console=False)  # `lab train` before the study
    other = train(resolve("with_aux", "smoke", 1, [*same, "ppo.gamma=0.98"]), console=False)  # another setup
    code = main(["sweep", "--study", str(grid), *[a for kv in same for a in ("--set", kv)]])
    out, err = capfd.readouterr()  # the worker's lines too
    assert code == 0, err[-2000:]
    assert f"seed 0 reuses run {made}" in out
    kids = {k.data.tags["idh.seed"]: k.info.run_id for k in finished_children("one_point")}
    assert kids["0"] == made and kids["1"] not in (made, other) and len(kids) == 2  # seed 1 trained: gamma differs
    assert "idh.study" not in tracking.get_run(other).data.tags


@pytest.mark.parametrize("args, needle", [
    (["sweep", "--study", "no_such_study"], "unknown study 'no_such_study'"),
    (["sweep", "--study", "dyn_coeffs", "--storage", "postgresql://nobody:secret@127.0.0.1:1/none"],
     "cannot open study storage postgresql://nobody:***@127.0.0.1:1/none"),
    (["sweep", "--study", "dyn_coeffs", "--storage", "redis://x"], "use a journal file PATH.log"),
    (["sweep", "--study", "dyn_coeffs", "--storage", "postgresql+psycopg2://nobody:secret@127.0.0.1/test"],
     "'postgresql+psycopg2://nobody:***@127.0.0.1/test': psycopg2 is not installed"),
    (["sweep", "--study", "dyn_coeffs", "--storage", "sqlite:///x.db"], "SQLite cannot hand out trials"),
    (["sweep", "--study", "dyn_coeffs", "--storage", "/no/such/dir/j.log"], "folder /no/such/dir does not exist"),
    (["sweep", "status", "--study", "dyn_coeffs"], "has not been started"),
])
def test_bad_study_input_is_one_line(tmp_path, lab_main, args, needle):
    code, _, err = lab_main(*args)
    assert code == 2 and needle in err and err.count("\n") == 1, err
    assert "secret" not in err
    if args[1] == "status":  # asking about a study must not create its storage
        assert not (tmp_path / "data" / "optuna" / "journal.log").exists()


def test_bad_study_file(tmp_path, lab_main):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nbase_config = "with_aux"\nprofile = "smoke"\nseeds = [0]\nkind = "grid"\n')
    code, _, err = lab_main("sweep", "--study", bad)
    assert code == 2 and "a grid study needs points" in err
    bad.write_text("name = [")
    code, _, err = lab_main("sweep", "--study", bad)
    assert code == 2 and "invalid TOML" in err and err.count("\n") == 1
    assert not (tmp_path / "data" / "optuna").exists()


@pytest.mark.parametrize("setting, needle", [
    ("ppo.init_noise_std=nan", "ppo.init_noise_std=nan: must be a finite number"),
    ("env.num_envs=0", "env.num_envs must be >= 1, got 0"),
    ("ppo.learning_rate=-1", "ppo.learning_rate must be > 0"),
    ("ppo.nosuch=1", "unknown config key 'ppo.nosuch'"),
])
def test_a_sweep_refuses_what_its_trainings_would_before_anything_exists(tmp_path, env, capsys, setting, needle):
    from lab.cli import main

    _, path = study_file(tmp_path, trials=2)
    assert main(["sweep", "--study", path, "--set", setting]) == 2  # in this process: the refusal comes first
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1, err
    assert not (tmp_path / "data").exists()  # no study store, no MLflow store, no worker


def test_a_student_stage_setting_distill_would_refuse_is_one_line_before_anything_exists(tmp_path, lab_main):
    grid = tmp_path / "bad_student.toml"
    grid.write_text(STUDENT_GRID.format(name="bad_student", results=tmp_path / "r").replace(
        '"iterations=1"', '"beta_start=1.5"'))
    code, _, err = lab_main("sweep", "--study", grid)
    assert code == 2 and err.count("\n") == 1, err
    assert "study bad_student [student] distill: distill beta_start must lie in [0, 1]" in err
    assert not (tmp_path / "data").exists() and not (tmp_path / "r").exists()


def test_a_search_space_corner_outside_the_config_is_refused(tmp_path, env, capsys):
    from lab.cli import main

    _, path = study_file(tmp_path, trials=2)
    text = open(path).read().replace("w_dyn = [-1e-1, -1e-4]", "w_dyn = [-1e-1, -1e-4]\nalpha_zero_share = false")
    open(path, "w").write(text.replace('base_config = "with_aux"', 'base_config = "baseline"'))
    assert main(["sweep", "--study", path]) == 2  # baseline has no ID head for the coefficients
    err = capsys.readouterr().err
    assert "(baseline): idh.alpha_dyn and idh.w_dyn need the ID head" in err, err


@pytest.mark.slow
def test_diverging_trainings_fail_their_trials_and_the_study_exits_3(tmp_path, env, capfd):
    from lab.cli import main

    name, path = study_file(tmp_path, trials=2)
    study_path_of[name] = path
    code = main(["sweep", "--study", path, "--set", "ppo.learning_rate=1e30"])  # no exception: an exit status
    out, err = capfd.readouterr()  # the worker's output too (a process of its own, writing to the same fds)
    assert code == 3, err[-2000:]
    errors = err.strip().splitlines()
    assert len(errors) == 2 and all(e.startswith("error: trial ") and " FAILED: " in e for e in errors), err
    assert "Traceback" not in out + err
    assert out.count(" failed: the policy produced non-finite actions") == 2  # the worker's line for each trial
    states = [t["state"] for t in trial_states(name)["trials"]]
    assert states == ["FAIL", "FAIL"]  # both trials were tried; neither stopped the study
    assert finished_children(name) == []
    c = tracking.client()
    parents = c.search_runs([c.get_experiment_by_name("idh-smoke").experiment_id], "tags.`idh.kind` = 'trial'")
    assert sorted(r.info.status for r in parents) == ["FAILED", "FAILED"]  # not KILLED "its worker died"


def test_pruned_trial_stops_after_its_first_seed(tmp_path, env, monkeypatch):
    import optuna

    from lab.sweep import driver as S

    name, path = study_file(tmp_path, trials=1)
    spec = S.load_spec(path)
    storage = S.open_storage(None, spec)
    study = S.create_study(spec, storage)
    study.enqueue_trial({}, user_attrs={"queued": True})
    trial = study.ask()
    monkeypatch.setattr(type(trial), "should_prune", lambda self: True)
    with pytest.raises(optuna.TrialPruned, match="pruned after seed 0"):
        S.run_trial(trial, spec, 0.0)
    assert len(finished_children(name)) == 1  # seed 1 never trained
    assert trial.user_attrs["seeds_done"] == [0]


def test_a_trial_failed_as_stale_stops_its_live_worker_before_the_next_seed(tmp_path, env):
    # another process failed this worker's trial (its heartbeat lapsed) and re-queued it: training on
    # would duplicate the retry's seeds, so run_trial stops before training anything
    from optuna.trial import TrialState

    from lab.sweep.spec import load_spec
    from lab.sweep.study import create_study, enqueue_missing, open_storage
    from lab.sweep.trial import TrialTakenOver, run_trial

    name, path = study_file(tmp_path, trials=1)
    spec = load_spec(path)
    study = create_study(spec, open_storage(f"{tmp_path}/journal.log", spec))
    enqueue_missing(study, spec, None)
    trial = study.ask()
    assert trial.user_attrs["queued"]
    study.tell(trial.number, state=TrialState.FAIL)  # what fail_stale_trials does in the other process
    taken = []
    with pytest.raises(TrialTakenOver, match=f"trial {trial.number} was failed as stale"):
        run_trial(trial, spec, 0.0, taken)
    assert taken == [trial.number]
    assert finished_children(name) == []  # no seed was trained


def test_a_trial_failed_as_stale_mid_seed_stops_after_that_seed(tmp_path, env, monkeypatch):
    from optuna.trial import TrialState

    import lab.training.train
    from lab.sweep.spec import load_spec
    from lab.sweep.study import create_study, enqueue_missing, open_storage
    from lab.sweep.trial import TrialTakenOver, run_trial

    name, path = study_file(tmp_path, trials=1)
    spec = load_spec(path)
    study = create_study(spec, open_storage(f"{tmp_path}/journal.log", spec))
    enqueue_missing(study, spec, None)
    trial = study.ask()
    real_train = lab.training.train.train

    def train_then_go_stale(cfg, **kw):  # the other process fails the trial while seed 0 trains
        run_id = real_train(cfg, **kw)
        study.tell(trial.number, state=TrialState.FAIL)
        return run_id

    monkeypatch.setattr(lab.training.train, "train", train_then_go_stale)
    taken = []
    with pytest.raises(TrialTakenOver):
        run_trial(trial, spec, 0.0, taken)
    assert taken == [trial.number]
    kids = finished_children(name)
    assert [k.data.tags["idh.seed"] for k in kids] == ["0"]  # seed 1 never started; the retry reuses seed 0


@pytest.mark.parametrize("table, line, needle", [
    ("fault", "grace = 30", "unknown key fault.grace; known: heartbeat_s, grace_s, max_retry"),
    ("space", "alpha_dyn = 1e-3", "space.alpha_dyn must be list, got 0.001"),
    ("space", 'alpha_dyn = [1e-5, "a"]', "space.alpha_dyn must be a range [low, high]"),
    ("space", "w_dyn = [-1e-1]", "space.w_dyn must be a range [low, high], got [-0.1]"),
    ("objective", "last_k = true", "objective.last_k must be int, got True"),
    ("objective", "tracking_tolerance = nan", "objective.tracking_tolerance must be int or float, got nan"),
    ("objective", 'baseline_tracking = "best"', 'objective.baseline_tracking must be "auto" or a number'),
    ("pruner", 'kind = "hyperband"', "pruner.kind must be median or none, got 'hyperband'"),
    ("trainer", 'kind = "fake"', "trainer.kind must be ppo or stand_in, got 'fake'"),
    ("trainer", "seconds = -1", "trainer.seconds must be >= 0, got -1"),
    ("trainer", "wait = 1", "unknown key trainer.wait; known: kind, seconds"),
    ("student", "eval_runs = 0", "student.eval_runs must be >= 1, got 0"),
    ("student", "distill = [1]", "student.distill lists KEY=VALUE strings (lab distill --set), got [1]"),
])
def test_a_bad_key_or_value_in_a_study_table_is_named(tmp_path, table, line, needle):
    from lab.sweep.spec import load_spec
    from trainers.errors import UserInputError

    bad = tmp_path / "bad.toml"
    bad.write_text(f'name = "x"\nbase_config = "with_aux"\nprofile = "smoke"\nseeds = [0]\n[{table}]\n{line}\n')
    with pytest.raises(UserInputError) as err:
        load_spec(str(bad))
    assert needle in str(err.value) and "\n" not in str(err.value), str(err.value)
    bad.write_text('name = "x"\nbase_config = "with_aux"\nprofile = "smoke"\nseeds = [0]\n')
    assert load_spec(str(bad)).name == "x"  # the same file without the line is fine


# ------------------------------------------- kill -9 anywhere: each point exactly once, nothing left RUNNING
def test_status_table_keeps_a_gap_after_a_wide_seeds_cell():
    s = {"study": "paper", "best": None, "trials": [
        {"trial": 0, "state": "COMPLETE", "value": 1.5, "seeds_done": [0, 1, 2, 3, 4], "params": {"config": "baseline"}},
        {"trial": 1, "state": "RUNNING", "value": None, "seeds_done": [], "params": {"config": "with_aux"}}]}
    lines = S.format_status(s).splitlines()
    # "[0, 1, 2, 3, 4]" is 15 characters, wider than the "seeds done" header: the column widens to it
    assert lines[2].endswith("[0, 1, 2, 3, 4]  config=baseline")
    assert lines[3].endswith("[]               config=with_aux")
    assert lines[1].index("params") == lines[2].index("config=") == lines[3].index("config=")


STUDENT_GRID = """
name = "{name}"
base_config = "with_aux"
profile = "smoke"
seeds = [0]
kind = "grid"
points = ["with_aux"]
overrides = ["run.gait_eval_steps=0", "run.iterations=2"]
results = "{results}"
results_video_steps = 10
[student]
distill = ["iterations=1", "num_envs=4", "steps=4", "epochs=1", "minibatches=2", "com_reveal_s=0.0", "adapt_iterations=0",
           "average_iterations=0"]
eval_runs = 1
eval_steps = 20
check_eval_steps = 100
check_gait_envs = 2
""" + FAULT_TABLES


@pytest.mark.slow
def test_a_student_stage_distils_checks_logs_and_exports_each_seed_once(tmp_path, lab_main):
    """On the machine that trained the teacher: its student, the verdict of its ONNX export, the robot logs of
    both, both exported; the same command again redoes nothing. (A new machine, and changed DAgger settings: the
    next test.)"""
    from reports import robot_log as RL

    results = tmp_path / "results"
    grid = tmp_path / "students.toml"
    grid.write_text(STUDENT_GRID.format(name="students", results=results))
    assert lab_main("sweep", "--study", grid)[0] == 0
    c = tracking.client()
    runs = c.search_runs([c.get_experiment_by_name("idh-smoke").experiment_id], "tags.`idh.study` = 'students'")
    by_kind = {r.data.tags["idh.kind"]: r for r in runs if r.data.tags["idh.kind"] != "trial"}
    teacher, student = by_kind["teacher"], by_kind["student"]
    assert student.data.tags["idh.teacher"] == teacher.info.run_id and student.data.tags["idh.walks"] in ("yes", "no")
    assert [m.step for m in c.get_metric_history(student.info.run_id, "walk/seeds_walked")] == [0]
    # the verdict's speeds at each evaluation seed (step = the seed; 100 steps: 2 s, the forward command only)
    assert sorted(m.step for m in c.get_metric_history(student.info.run_id, "walk/protocol/forward_vx")) == [0, 1, 2]
    logs = tmp_path / "data" / "logs"
    made = {p.name: RL.read(str(p)).meta for p in logs.glob("*.parquet")}
    assert sorted(made) == ["with_aux_s0_student_e0.parquet", "with_aux_s0_teacher_e0.parquet"]
    assert made["with_aux_s0_student_e0.parquet"].policy == "student"
    assert made["with_aux_s0_student_e0.parquet"].run_id == student.info.run_id
    assert made["with_aux_s0_teacher_e0.parquet"].policy == "teacher"
    exported = {p.name for p in (results / "runs").iterdir()}
    assert exported == {teacher.info.run_id, student.info.run_id}
    assert (results / "runs" / student.info.run_id / "logs" / "with_aux_s0_student_e0.parquet").is_file()
    stamps = {p: p.stat().st_mtime_ns for p in [*logs.iterdir(), *results.rglob("*")] if p.is_file()}
    assert lab_main("sweep", "--study", grid)[0] == 0  # again: nothing left to do, nothing redone
    again = c.search_runs([c.get_experiment_by_name("idh-smoke").experiment_id], "tags.`idh.kind` != 'trial'")
    assert len(again) == 2 and {p: p.stat().st_mtime_ns for p in stamps} == stamps


@pytest.mark.slow
def test_a_teacher_is_committed_before_its_student_stage_and_new_machines_finish_and_redo_the_seed(
        tmp_path, lab_main, monkeypatch):
    """The session ends during the student stage: the trained teacher is in the results folder already. On a new
    machine (an empty store, the folder imported) the same sweep trains nothing, makes the student, and exports
    the teacher again with its robot logs, into its own folder (the same id). A third machine importing the
    finished folder has nothing to do; with the study's DAgger settings changed there, it distils a new student
    of the same teacher, writes its own logs and drops the old student from the folder."""
    import json

    from reports import robot_log as RL

    results = tmp_path / "results"
    grid = tmp_path / "cut.toml"
    grid.write_text(STUDENT_GRID.format(name="cut", results=results))
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "export").write_text("")  # the stage's `lab export` of the student fails: it ends there
    lab_main("sweep", "--study", grid)
    c = tracking.client()
    teacher = c.search_runs([c.get_experiment_by_name("idh-smoke").experiment_id], "tags.`idh.kind` = 'teacher'")[0]
    tid = teacher.info.run_id
    manifest = json.load(open(results / "manifest.json"))
    assert manifest["runs"] == [tid] and not any("/logs/" in f["file"] for f in manifest["files"])
    # the second machine finishes the seed
    monkeypatch.setenv("IDH_DATA_DIR", str(tmp_path / "new"))
    assert lab_main("results", "import", results)[0] == 0
    assert lab_main("sweep", "--study", grid)[0] == 0
    c = tracking.client()  # the new machine's store
    runs = c.search_runs([c.get_experiment_by_name("idh-smoke").experiment_id], "tags.`idh.kind` != 'trial'")
    assert sorted(r.data.tags["idh.kind"] for r in runs) == ["student", "teacher"]  # the teacher not trained again
    student = next(r for r in runs if r.data.tags["idh.kind"] == "student")
    assert next(r for r in runs if r.data.tags["idh.kind"] == "teacher").data.tags["idh.source_run_id"] == tid
    exported = sorted([tid, student.info.run_id])
    assert sorted(json.load(open(results / "manifest.json"))["runs"]) == exported
    log = RL.read(str(results / "runs" / tid / "logs" / "with_aux_s0_teacher_e0.parquet"))
    assert log.meta.run_id == tid and log.meta.policy == "teacher"  # made here, under the id it was exported as
    assert json.load(open(results / "runs" / student.info.run_id / "run.json"))["tags"]["idh.teacher"] == tid
    # a third machine: the finished folder imported, the same command: nothing to do
    monkeypatch.setenv("IDH_DATA_DIR", str(tmp_path / "third"))
    assert lab_main("results", "import", results)[0] == 0
    assert lab_main("sweep", "--study", grid)[0] == 0
    c = tracking.client()
    moved = c.search_runs([c.get_experiment_by_name("idh-smoke").experiment_id], "tags.`idh.kind` != 'trial'")
    assert sorted(r.data.tags["idh.kind"] for r in moved) == ["student", "teacher"]  # the imported two, no new one
    assert sorted(p.name for p in (results / "runs").iterdir()) == exported
    # ... and the study's DAgger settings changed there: a new student of the same teacher, its own logs, the old
    # one dropped from the results
    grid.write_text(STUDENT_GRID.format(name="cut", results=results).replace('"iterations=1"', '"iterations=2"'))
    assert lab_main("sweep", "--study", grid)[0] == 0
    runs = c.search_runs([c.get_experiment_by_name("idh-smoke").experiment_id], "tags.`idh.kind` = 'student'")
    new = next(r for r in runs if r.data.params["distill.iterations"] == "2")
    assert len(runs) == 2 and len(c.search_runs([c.get_experiment_by_name("idh-smoke").experiment_id],
                                                "tags.`idh.kind` = 'teacher'")) == 1  # no teacher trained
    assert RL.read(str(tmp_path / "third" / "logs" / "with_aux_s0_student_e0.parquet")).meta.run_id == new.info.run_id
    assert {p.name for p in (results / "runs").iterdir()} == {tid, new.info.run_id}
    assert json.load(open(results / "manifest.json"))["runs"] == sorted([tid, new.info.run_id])


@pytest.mark.parametrize("line, needle", [
    ("results_video_seeds = 0", "results_video_seeds lists the seeds whose exports carry a gait GIF (e.g. [0]), got 0"),
    ('results_video_seeds = ["0"]', "results_video_seeds lists the seeds whose exports carry a gait GIF"),
    ("results_video_steps = -2", "results_video_steps must be an integer >= 0 (0: no GIF; -1 or unset"),
])
def test_a_bad_results_video_setting_is_named(tmp_path, line, needle):
    from lab.sweep.spec import load_spec
    from trainers.errors import UserInputError

    bad = tmp_path / "bad.toml"
    bad.write_text(f'name = "x"\nbase_config = "with_aux"\nprofile = "smoke"\nseeds = [0]\n{line}\n')
    with pytest.raises(UserInputError) as err:
        load_spec(str(bad))
    assert needle in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_only_the_listed_seeds_exports_carry_a_gait_gif(tmp_path):
    from lab.sweep.spec import load_spec
    from lab.sweep.student_stage import carries_video

    def spec(extra: str):
        path = tmp_path / "s.toml"
        path.write_text(f'name = "x"\nbase_config = "with_aux"\nprofile = "smoke"\nseeds = [0, 1]\n{extra}\n')
        return load_spec(str(path))

    listed = spec("results_video_seeds = [0]")
    assert carries_video(listed, 0) and not carries_video(listed, 1)
    assert carries_video(spec(""), 0) and carries_video(spec(""), 1)  # unset: every seed
    assert not carries_video(spec("results_video_steps = 0\nresults_video_seeds = [0]"), 0)  # 0 steps: none
    assert load_spec("studies/paper.toml").results_video_seeds == [0]


def test_a_worker_imports_up_front_every_module_a_trial_imports_on_its_way(tmp_path):
    """A module a trial first imports at its student stage, hours in, would be read from the checkout as it is
    then: every function-level import of the trial and its student stage is done when a worker starts."""
    import ast
    import json

    lazy = set()
    for path in ("lab/sweep/trial.py", "lab/sweep/student_stage.py"):
        for fn in ast.walk(ast.parse(open(path).read())):
            if isinstance(fn, ast.FunctionDef):
                lazy |= {n.module for n in ast.walk(fn) if isinstance(n, ast.ImportFrom) and n.module.startswith(
                    ("lab.", "reports.", "trainers."))}
    assert "lab.training.distill" in lazy and "lab.results.export" in lazy  # what the stage imports late
    code = ("import json, sys; from lab.sweep.driver import _import_the_pipeline as f; f(); "
            "print(json.dumps(sorted(sys.modules)))")
    loaded = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                       check=True).stdout.splitlines()[-1])
    assert lazy <= set(loaded), sorted(lazy - set(loaded))


def test_a_point_done_under_other_student_settings_is_queued_again(tmp_path):
    """`lab sweep` again after [student] changed: the grid's done points are not done for the new settings."""
    from lab.sweep.spec import load_spec
    from lab.sweep.study import STAGE_KEY, create_study, enqueue_missing, open_storage, stage_key

    path = tmp_path / "students.toml"
    path.write_text(STUDENT_GRID.format(name="keyed", results=tmp_path / "r"))
    spec = load_spec(str(path))
    study = create_study(spec, open_storage(f"{tmp_path}/journal.log", spec))
    assert enqueue_missing(study, spec, None) == 1
    trial = study.ask()
    assert trial.user_attrs[STAGE_KEY] == stage_key(spec) != ""
    study.tell(trial.number, 1.0)  # done under these settings
    assert enqueue_missing(study, spec, None) == 0
    path.write_text(STUDENT_GRID.format(name="keyed", results=tmp_path / "r").replace('"iterations=1"', '"iterations=2"'))
    changed = load_spec(str(path))
    assert stage_key(changed) != stage_key(spec)
    assert enqueue_missing(study, changed, None) == 1  # queued again; the rerun reuses the point's teachers
    assert enqueue_missing(study, changed, None) == 0
    rows = S.status("keyed", f"{tmp_path}/journal.log", changed)["trials"]
    assert [(r["state"], r["superseded"]) for r in rows] == [("COMPLETE", True), ("WAITING", False)]
    lines = S.format_status(S.status("keyed", f"{tmp_path}/journal.log", changed)).splitlines()
    assert lines[2].endswith("(superseded: done under other student settings)") and "superseded" not in lines[3]
    assert lines[-1] == "best: none yet"  # the superseded trial's value is not the study's
    no_student = tmp_path / "plain.toml"
    no_student.write_text(STUDENT_GRID.split("[student]")[0].format(name="plain", results=tmp_path / "r") + FAULT_TABLES)
    assert stage_key(load_spec(str(no_student))) == ""


def test_a_dagger_field_added_at_its_old_behaviour_keeps_the_stage_key(tmp_path):
    """A DaggerConfig field added later (ADDED_DAGGER_FIELDS) at the value that does what distillation did before
    it leaves the key as it was, so trials done before the field still count; at another value it changes it."""
    import dataclasses
    import hashlib
    import json

    from lab.sweep import study as ST
    from lab.sweep.spec import load_spec
    from lab.training.distill import dagger_config

    path = tmp_path / "students.toml"
    path.write_text(STUDENT_GRID.format(name="keyed", results=tmp_path / "r"))
    spec = load_spec(str(path))
    # the key as computed before the added fields existed: the other fields and [student]'s evaluation settings
    before = {k: v for k, v in dataclasses.asdict(dagger_config(spec.student["distill"])).items()
              if k not in ST.ADDED_DAGGER_FIELDS}
    settings = {"distill": before, "eval_runs": 1, "eval_steps": 20, "check_eval_steps": 100, "check_gait_envs": 2}
    assert ST.stage_key(spec) == hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:12]
    assert set(ST.ADDED_DAGGER_FIELDS) <= {f.name for f in dataclasses.fields(dagger_config([]))}
    for added in ('"history_fill=zeros"', '"rl_iterations=1"', '"protocol_share=0.5"', '"adapt_critic_iterations=5"'):
        path.write_text(STUDENT_GRID.format(name="keyed", results=tmp_path / "r").replace('"epochs=1"', f'"epochs=1", {added}'))
        assert ST.stage_key(load_spec(str(path))) != ST.stage_key(spec), added


def test_a_student_counts_for_the_study_only_under_its_dagger_settings(lab_env):
    """student_of: the latest FINISHED student of the teacher with every distill.* param equal, the seed among
    them; a field the run has no param for (added to DaggerConfig after it) counts at its ``before`` value, the
    behaviour it was distilled with, even where the field's default has changed since."""
    import dataclasses

    from lab.sweep.student_stage import student_of
    from trainers.student.dagger import DaggerConfig

    c = tracking.client()
    exp = tracking.experiment_id("idh-students")
    teacher = c.create_run(exp, tags={"idh.kind": "teacher"}).info.run_id
    defaults = {**dataclasses.asdict(DaggerConfig()), "seed": 0}

    def student(params: dict, status: str = "FINISHED", of: str = teacher) -> str:
        rid = c.create_run(exp, tags={"idh.kind": "student", "idh.teacher": of}).info.run_id
        for k, v in params.items():
            c.log_param(rid, f"distill.{k}", v)
        c.set_terminated(rid, status)
        return rid

    older = student({k: v for k, v in defaults.items() if k != "select_checkpoint"})  # before the field existed
    assert student_of(teacher, defaults, defaults) == older
    assert student_of(teacher, {**defaults, "select_checkpoint": "validation"}, defaults) is None
    student({**defaults, "iterations": 7})  # other settings: not this study's
    student(defaults, status="KILLED")  # cut off: no student
    assert student_of(teacher, defaults, defaults) == older
    assert student_of(teacher, {**defaults, "iterations": 7}, defaults) != older
    # another distillation seed is another student
    other_seed = student({**defaults, "seed": 1})
    assert student_of(teacher, defaults, defaults) == older
    assert student_of(teacher, {**defaults, "seed": 1}, defaults) == other_seed
    # a field whose default changed after it was added (com_reveal_s: 0 before it existed, 2.0 since): a run
    # without its param was distilled at the old value, so it is no student of the new default
    second = c.create_run(exp, tags={"idh.kind": "teacher"}).info.run_id
    now = {**defaults, "com_reveal_s": 2.0}
    before = {**now, "com_reveal_s": 0.0}
    d5 = student({k: v for k, v in now.items() if k != "com_reveal_s"}, of=second)
    assert student_of(second, before, before) == d5
    assert student_of(second, now, before) is None
    # a param missing with no before value: not a match
    assert student_of(second, before, {}) is None


def test_a_teacher_exported_before_its_student_stage_renders_no_gif_until_its_final_export(tmp_path, monkeypatch):
    """A trial exports its teacher twice when a student stage follows (at once, then beside its robot logs): the
    first export without the GIF, which the second renders (once, not twice)."""
    from types import SimpleNamespace

    import lab.results.export as results
    from lab.sweep import student_stage
    from lab.sweep.spec import load_spec

    path = tmp_path / "s.toml"
    path.write_text(f'name = "x"\nbase_config = "with_aux"\nprofile = "smoke"\nseeds = [0]\nresults = "{tmp_path}"\n')
    spec = load_spec(str(path))
    run = SimpleNamespace(data=SimpleNamespace(tags={"idh.seed": "0"}))
    monkeypatch.setattr(student_stage.tracking, "client", lambda: SimpleNamespace(get_run=lambda rid: run))
    monkeypatch.setattr(results, "is_exported", lambda *a: False)
    calls = []
    monkeypatch.setattr(results, "export_results", lambda runs, out, **kw: calls.append(kw["video"]))
    student_stage.export_missing(["t"], spec, progress=False, video=False)
    student_stage.export_missing(["t"], spec, progress=False)
    assert calls == [False, True]
