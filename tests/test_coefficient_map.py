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
    from reports.coefficient_map import log_objectives as log_values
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


def _rows(points: dict, walks: dict | None = None):
    """A map's teacher table from {(alpha, w, head): [torque rate per seed]}; every other metric 1.0."""
    import pandas as pd

    from reports.coefficient_map import METRICS

    rows = []
    for (alpha, w, head), values in points.items():
        for seed, v in enumerate(values):
            rows.append({"run_id": f"{alpha}-{w}-{seed}", "alpha_dyn": alpha, "w_dyn": w, "head": head, "seed": seed,
                         "walks": (walks or {}).get((alpha, w, seed), True),
                         **{m: 1.0 for m in METRICS}, "torque_rate_rms": v})
    return pd.DataFrame(rows)


BASE = (0.0, 0.0, False)


def test_the_change_vs_baseline_and_its_welch_interval_by_hand():
    from scipy import stats as st

    from reports.coefficient_map import change_ci

    base, x = [100.0, 110.0, 90.0], [80.0, 85.0, 75.0]  # means 100 and 80: -20%
    d, lo, hi = change_ci(x, base)
    se = math.sqrt(100.0 / 3 + 25.0 / 3)  # s^2: 100 (base), 25 (x)
    df = (100 / 3 + 25 / 3) ** 2 / ((100 / 3) ** 2 / 2 + (25 / 3) ** 2 / 2)
    half = st.t.ppf(0.975, df) * se / 100.0
    assert d == pytest.approx(-0.2) and (lo, hi) == pytest.approx((-0.2 - half, -0.2 + half))


def test_the_slope_of_an_exact_dose_response_is_exact():
    from reports.coefficient_map import slope_ci

    log_w = np.array([-3.0, -2.0, -1.0, -3.0, -2.0, -1.0])
    b, lo, hi, n = slope_ci(log_w, 50.0 - 7.0 * log_w)  # y = 50 - 7 log10|w|: 7 more per decade less penalty
    assert (b, lo, hi, n) == pytest.approx((-7.0, -7.0, -7.0, 6))
    assert math.isnan(slope_ci([-2.0, -2.0, -2.0], [1.0, 2.0, 3.0])[0])  # one dose: no slope


def test_the_verdict_both_ways():
    from reports.coefficient_map import verdict

    lower = _rows({BASE: [100.0, 102.0, 98.0, 101.0, 99.0], (0.0, -0.01, True): [80.0, 81.0, 79.0]})
    v = verdict(lower)
    assert v["answer"] and v["points"][0]["lowers"] and v["points"][0]["change"] == pytest.approx(-0.2)
    same = _rows({BASE: [100.0, 102.0, 98.0, 101.0, 99.0], (0.0, -0.01, True): [98.0, 102.0, 100.0]})
    assert not verdict(same)["answer"]
    # 5% lower, the interval below 0: lower, but not by the verdict's 10%
    little = _rows({BASE: [100.0, 102.0, 98.0, 101.0, 99.0], (0.0, -0.01, True): [95.0, 95.5, 94.5]})
    v = verdict(little)
    assert v["points"][0]["high"] < 0 and not v["answer"]
    # lower by 20% on average but only because a falling teacher is left out: the walking ones decide
    falls = _rows({BASE: [100.0, 102.0, 98.0, 101.0, 99.0], (0.0, -0.1, True): [40.0, 99.0, 101.0]},
                  walks={(0.0, -0.1, 0): False})
    assert not verdict(falls)["answer"] and verdict(falls)["points"][0]["walking"] == 2


def test_the_front_keeps_the_points_nothing_beats_on_both():
    from reports.coefficient_map import front

    df = _rows({BASE: [100.0, 100.0], (0.0, -0.01, True): [90.0, 90.0], (0.0, -0.1, True): [95.0, 95.0]})
    df.loc[df["w_dyn"] == -0.01, "tracking_error_rms"] = 0.2  # lower torque rate, worse tracking
    df.loc[df["w_dyn"] == -0.1, "tracking_error_rms"] = 0.1
    df.loc[~df["head"], "tracking_error_rms"] = 0.15  # beaten by w -0.1 on both
    assert sorted(front(df, "torque_rate_rms")) == [(0.0, -0.1, True), (0.0, -0.01, True)]


def test_the_map_report_of_the_committed_fixture_regenerates_from_its_files(lab_main, tmp_path):
    study = PROJECT_ROOT / "tests" / "fixtures" / "map_mini.toml"
    code, out, err = lab_main("report", "--study", study, "--out", tmp_path / "map")
    assert code == 0, err
    summary = (tmp_path / "map" / "map_summary.md").read_text()
    assert summary.startswith("The map holds 6 of its 6 teachers (0 walk at evaluation seeds 0-2): 6 reused from "
                              "results-mini, 0 trained for it")
    assert "No dose does at this scale" in (tmp_path / "map" / "map_verdict.md").read_text()
    import pandas as pd

    runs = pd.read_csv(tmp_path / "map" / "map_runs.csv")
    assert len(runs) == 6 and set(runs["seed"]) == {0, 1} and not runs["walks"].any()
    assert {p.name for p in (tmp_path / "map").iterdir()} >= {"dose_response.png", "pareto.png", "index.md"}
    _, _, err = lab_main("report", "--study", study, "--out", tmp_path / "m2", "--table", "rewards")
    assert "is a coefficient map" in err


def test_the_gait_adjusted_slope_removes_a_gait_the_doses_drew():
    """y = 50 - 7 log10|w| + 20 lateral, and the strong doses happened to draw trots (low lateral): the plain
    slope takes the gait for the dose, the adjusted one is -7 again."""
    from reports.coefficient_map import slope_ci

    log_w = np.array([-3.0, -3.0, -2.0, -2.0, -1.0, -1.0])
    lateral = np.array([0.3, 0.2, 0.0, -0.1, -0.5, -0.6])
    ipsi = np.array([0.1, -0.1, 0.05, -0.05, 0.0, 0.02])
    y = 50 - 7 * log_w + 20 * lateral
    assert slope_ci(log_w, y)[0] < -10  # confounded
    b, lo, hi, n = slope_ci(log_w, y, covariates=np.column_stack([lateral, ipsi]))
    assert (b, lo, hi, n) == pytest.approx((-7.0, -7.0, -7.0, 6), abs=1e-6)
