"""Sweeps under faults on the paper's grid: leases of live and killed workers, kill -9 of the parent and reruns
that train each point exactly once (journal and PostgreSQL). A module of its own so that `make test`'s two
processes share the sweep tests (test_sweep.py holds the rest)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import uuid
from datetime import datetime, timedelta, timezone
from types import SimpleNamespace

import pytest

from lab.sweep import driver as S
from lab.sweep import storage as sweep_storage
from lab.store import tracking
from test_sweep import FAULT_TABLES, POSTGRES, env  # noqa: F401 (env: the fixture its tests take)

GRID = """
name = "{name}"
base_config = "with_aux"
profile = "smoke"
seeds = [0, 1]
kind = "grid"
points = ["baseline", "no_aux", "with_aux"]
overrides = ["run.iterations={iterations}", "run.gait_eval_steps=0"]
""" + FAULT_TABLES




def grid_file(tmp_path, iterations=3):
    name = f"grid_{uuid.uuid4().hex[:8]}"
    path = tmp_path / f"{name}.toml"
    path.write_text(GRID.format(name=name, iterations=iterations))
    return name, str(path)


def study_runs(name, status=None):
    c = tracking.client()
    exp = c.get_experiment_by_name("idh-smoke")
    if exp is None:
        return []
    runs = c.search_runs([exp.experiment_id], f"tags.`idh.study` = '{name}'", max_results=1000)
    return [r for r in runs if status is None or r.info.status == status]


def finished_teachers(name):
    return [r for r in study_runs(name, "FINISHED") if r.data.tags.get("idh.kind") == "teacher"]


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is dead, only not reaped yet
        return f.read().split(")")[-1].split()[0] != "Z"


def descendants(pid):
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    kids = [int(x) for x in out]
    return kids + [g for k in kids for g in descendants(k)]


# -------------------------------------------------------------------------------------- unit level
def test_a_grid_study_queues_each_point_once_even_while_they_wait(tmp_path, env):
    # a WAITING trial has no params yet (its point is in fixed_params): a re-run must still count it
    name, path = grid_file(tmp_path)
    spec = S.load_spec(path)
    study = S.create_study(spec, S.open_storage(None, spec))
    assert S.enqueue_missing(study, spec, None) == 3
    assert S.enqueue_missing(study, spec, None) == 0
    assert len(study.get_trials(deepcopy=False)) == 3


def test_a_lease_is_held_while_its_worker_lives_and_free_after_kill_9(tmp_path, env):
    code = ("import time; from lab.sweep.storage import WorkerLease; l = WorkerLease(); print(l.path, flush=True); "
            "time.sleep(60)")
    p = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True)
    path = p.stdout.readline().strip()
    assert sweep_storage.lease_is_held(path)
    assert sweep_storage.lease_is_held(path)  # probing does not take it
    p.kill()
    p.wait()
    assert not sweep_storage.lease_is_held(path)
    assert not sweep_storage.lease_is_held(str(tmp_path / "never-written.lock"))


def test_orphaned_reads_the_lease_of_this_trial_only(tmp_path, env):
    lease = sweep_storage.WorkerLease()
    host = lease.host
    start = datetime.now(timezone.utc) - timedelta(seconds=5)

    def trial(number, worker, started=start):
        return SimpleNamespace(number=number, user_attrs={"worker": worker} if worker else {}, datetime_start=started)

    mine = {"host": host, "lease": lease.path, "trial": 7}
    dead = {"host": host, "lease": str(tmp_path / "gone.lock"), "trial": 7}
    assert not sweep_storage.orphaned(trial(7, mine), journal=True)
    assert sweep_storage.orphaned(trial(7, dead), journal=True)
    assert not sweep_storage.orphaned(trial(7, {**dead, "host": "another-host"}), journal=True)  # heartbeats decide
    # a retry (trial 9) inherits trial 7's attr; until its worker claims it, only its age counts
    assert not sweep_storage.orphaned(trial(9, dead), journal=True)
    old = start - timedelta(seconds=sweep_storage.UNCLAIMED_S)
    assert sweep_storage.orphaned(trial(9, dead, old), journal=True)
    assert not sweep_storage.orphaned(trial(9, None, old), journal=False)  # PostgreSQL: heartbeats decide


# ------------------------------------------------------------------------------------ end to end
@pytest.mark.parametrize("storage, kill_points", [
    (None, (1, 3)),
    pytest.param("postgresql://root@127.0.0.1:5432/test", (2,), marks=POSTGRES.marks),
])
@pytest.mark.slow
def test_kill_9_of_the_parent_then_reruns_train_each_point_exactly_once(tmp_path, env, storage, kill_points):
    # kill_points: finished trainings before each kill (the first seeds, then mid-study); each kill is
    # followed by a re-run, and a search study resumes through the same code (enqueue_missing, recover)
    name, path = grid_file(tmp_path, iterations=3)
    args = [sys.executable, "-m", "lab.cli", "sweep", "--study", path, "--workers", "2"]
    args += ["--storage", storage] if storage else []
    for kill_after in kill_points:
        parent = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 300
        while time.time() < deadline and len(finished_teachers(name)) < kill_after:
            time.sleep(0.2)
        workers = descendants(parent.pid)
        assert workers, "the parent had no workers when killed"
        parent.kill()
        parent.wait()
        deadline = time.time() + 10
        while time.time() < deadline and any(alive(w) for w in workers):
            time.sleep(0.1)
        assert not any(alive(w) for w in workers), "a worker outlived its killed parent"
    done = subprocess.run(args, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    kids = finished_teachers(name)
    pairs = [(k.data.tags["idh.config"], k.data.tags["idh.seed"]) for k in kids]
    assert sorted(pairs) == sorted((c, str(s)) for c in ("baseline", "no_aux", "with_aux") for s in (0, 1)), pairs
    assert study_runs(name, "RUNNING") == []
    spec = S.load_spec(path)
    study = S.create_study(spec, S.open_storage(storage, spec))
    states = [t.state.name for t in study.get_trials(deepcopy=False)]
    assert "RUNNING" not in states and "WAITING" not in states and states.count("COMPLETE") == 3, states
