"""The coefficient map (studies/dyn_coeffs.toml): its points, its objectives read from robot logs, walking as
Optuna's constraint (a teacher that does not walk is never on the front), and a stand-in dry run of the study file."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.store.paths import PROJECT_ROOT
from lab.sweep.map_design import OBJECTIVES, map_points, map_trials
from lab.sweep.spec import load_spec


def test_the_study_file_is_the_stated_design():
    spec = load_spec("dyn_coeffs")
    points = map_points(spec)
    new = [p for p in points if len(p.seeds) == 2]
    assert len(new) == 9 and sum(len(p.seeds) for p in new) == 18  # 18 new teachers
    assert {p.alpha_dyn for p in new} == {0.0, 3e-4, 3e-3}
    assert min(p.w_dyn for p in new) == -0.1 and max(p.w_dyn for p in points if p.head) == -5e-4
    reused = {(p.config, p.alpha_dyn, p.w_dyn) for p in points if len(p.seeds) == 5}
    assert reused == {("baseline", 0.0, 0.0), ("with_aux", 0.0, -5e-4), ("with_aux", 3e-4, -1e-2)}
    trials = map_trials(spec)
    assert len(trials) == 33 and {s for _, s in trials[:12]} == {0}  # seed 0 of every point first


@pytest.mark.parametrize("points, needle", [
    ("[]", "a map needs points"),
    ('[{alpha_dyn = 0.0}]', "missing w_dyn"),
    ('[{alpha_dyn = 0.0, w_dyn = 0.1}]', "w_dyn <= 0 (a penalty)"),
    ('[{config = "nope"}]', "unknown configuration 'nope'"),
    ('[{config = "baseline", w_dyn = -0.1}]', "config = NAME or alpha_dyn and w_dyn, not both"),
    ('[{alpha_dyn = 0.0, w_dyn = -0.1}, {alpha_dyn = 0.0, w_dyn = -0.1}]', "listed twice"),
    ('[{alpha_dyn = 0.0, w_dyn = -0.1, seeds = []}]', "seeds must be a non-empty list"),
    ('["with_aux"]', "must be a table"),
])
def test_a_bad_point_is_one_line(tmp_path, points, needle):
    from trainers.errors import UserInputError

    path = tmp_path / "m.toml"
    path.write_text(f'name = "m"\nbase_config = "with_aux"\nprofile = "cpu"\nseeds = [0]\nkind = "map"\n'
                    f'points = {points}\n')
    with pytest.raises(UserInputError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        load_spec(str(path))


def test_the_objectives_are_read_from_the_robot_log(tmp_path):
    """tau_j = A sin(w t + j) at dt: its torque-rate RMS is 2 A sin(w dt / 2) / (sqrt(2) dt) (a sine's difference
    quotient); the base runs the command exactly, then 0.1 m/s fast: tracking error 0, then 0.1."""
    from lab.sweep.map_trial import log_values
    from lab.sweep.stand_in import stand_in_log
    from reports.robot_log import write

    log = stand_in_log(3e-4, -1e-2, 0, "x")  # with_aux's point: d = 0, A = 10 N m
    path = str(tmp_path / "a.parquet")
    write(log, path)
    values = log_values(path)
    assert set(values) == set(OBJECTIVES)
    w, dt = 2 * math.pi * 2.0, 0.02
    assert values["torque_rate_rms"] == pytest.approx(2 * 10 * math.sin(w * dt / 2) / (math.sqrt(2) * dt), rel=0.01)
    assert values["torque_mean"] == pytest.approx(10 * 2 / math.pi, rel=0.02)  # mean |A sin| = 2A / pi
    assert values["tracking_error_rms"] == pytest.approx(0.0, abs=1e-6)
    log.frame["base_vx"] = log.frame["base_vx"] + 0.1
    write(log, path)
    assert log_values(path)["tracking_error_rms"] == pytest.approx(0.1, rel=1e-5)


def test_a_teacher_that_does_not_walk_is_never_on_the_front_however_it_scores():
    import optuna

    from lab.sweep.map_design import set_walks
    from lab.sweep.study import create_study

    spec = load_spec("dyn_coeffs")
    study = create_study(spec, optuna.storages.InMemoryStorage())
    for values, walks in (((100.0, 10.0, 500.0, 5.0, 0.05), True),   # walks
                          ((50.0, 5.0, 250.0, 2.5, 0.02), False),     # better on every objective, falls
                          ((120.0, 12.0, 600.0, 6.0, 0.06), True)):   # walks, dominated by the first
        trial = study.ask()
        set_walks(trial, walks)
        study.tell(trial, values)
    front = study.best_trials
    assert [t.values for t in front] == [[100.0, 10.0, 500.0, 5.0, 0.05]]
    assert [t.system_attrs["constraints:walks"] for t in study.trials] == [0.0, 1.0, 0.0]


def test_a_map_that_reuses_a_folder_not_imported_is_refused_before_it_trains(lab_main):
    code, _, err = lab_main("sweep", "--study", "dyn_coeffs")
    assert code == 2 and "run `lab results import" in err and "results/cpu-paper` first" in err
    assert err.count("\n") == 1


@pytest.mark.slow
def test_a_stand_in_dry_run_of_the_study_file_passes_in_seconds(tmp_path, lab_main):
    text = (PROJECT_ROOT / "studies" / "dyn_coeffs.toml").read_text()
    dry = tmp_path / "dry.toml"
    dry.write_text(text.replace('kind = "ppo" ', 'kind = "stand_in"').replace("seconds = 1\n", "seconds = 0\n"))
    code, out, err = lab_main("sweep", "--study", dry)
    assert code == 0, err[-2000:]
    assert "teachers: 33 done, 0 running, 0 left" in out
    code, out, _ = lab_main("sweep", "status", "--study", dry, "--json")
    import json

    s = json.loads(out)
    walks = {r["point"]: sum(r["walks"]) for r in s["points"]}
    assert {k for k, v in walks.items() if v == 0} == {"alpha 0, w -0.1", "alpha 0.0003, w -0.1", "alpha 0.003, w -0.1"}
    # the stand-in's torque rate grows with the distance from with_aux's point: with_aux seed 0 is the front
    assert len(s["front"]) == 1 and s["front"][0]["params"] == {"alpha_dyn": 3e-4, "w_dyn": -1e-2, "head": True,
                                                                "seed": 0}
    assert lab_main("sweep", "--study", dry)[0] == 0  # resumed: nothing left to do, nothing done twice
    assert np.isclose(json.loads(lab_main("sweep", "status", "--study", dry, "--json")[1])["done"], 33)
