"""Reports never mix unlike runs: one setup (config hash without the seed) per column, one profile."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from lab.reporting.report_data import one_setup_per_config
from trainers.errors import UserInputError


def _run(config, setup, profile="cpu", alpha="0.0003", w="-0.01", seed=0):
    params = {"idh.head": str(config != "baseline"), "idh.alpha_dyn": alpha, "idh.w_dyn": w,
              "idh.reward_reduce": "mean", "idh.reward_dt": "True", "idh.reward_inside_clip": "False"}
    tags = {"idh.config": config, "idh.config_hash": setup, "idh.profile": profile, "idh.seed": str(seed)}
    return SimpleNamespace(data=SimpleNamespace(params=params, tags=tags), info=SimpleNamespace(run_id=f"{setup}{seed}"))


def test_one_setup_per_column_is_described_for_the_caption():
    runs = [_run("baseline", "aaaa1111", seed=s) for s in (0, 1)] + [_run("with_aux", "bbbb2222", seed=s) for s in (0, 1)]
    setups = one_setup_per_config(runs)
    assert setups["baseline"] == "profile cpu"
    assert setups["with_aux"] == "profile cpu, alpha_dyn 0.0003, w_dyn -0.01 (r_dyn: mean over joints x dt, outside the clip)"


def test_a_column_of_several_coefficient_sets_is_refused_with_the_list():
    runs = [_run("with_aux", "bbbb2222"), _run("with_aux", "cccc3333", alpha="0.001"), _run("with_aux", "cccc3333",
                                                                                          alpha="0.001", seed=1)]
    with pytest.raises(UserInputError) as err:
        one_setup_per_config(runs)
    msg = str(err.value)
    assert "2 setups (bbbb2222: 1 run(s), cccc3333: 2 run(s))" in msg and "differ in idh.alpha_dyn: 0.0003 / 0.001;" in msg
    assert "choose one with --where idh.alpha_dyn=VALUE, --study or --runs" in msg and "\n" not in msg


def test_where_picks_one_setup_by_its_recorded_config():
    from lab.reporting.report_data import filter_where

    runs = [_run("with_aux", "bbbb2222"), _run("with_aux", "cccc3333", alpha="0.001"), _run("with_aux", "cccc3333",
                                                                                          alpha="0.001", seed=1)]
    assert [r.info.run_id for r in filter_where(runs, ["idh.alpha_dyn=1e-3"])] == ["cccc33330", "cccc33331"]
    assert [r.info.run_id for r in filter_where(runs, ["idh.alpha_dyn=0.0003"])] == ["bbbb22220"]
    assert filter_where(runs, ["idh.alpha_dyn=0.5"]) == []
    one_setup_per_config(filter_where(runs, ["idh.alpha_dyn=0.001"]))  # one setup now: no error
    with pytest.raises(UserInputError, match="--where run.nosuch: no selected run records this key"):
        filter_where(runs, ["run.nosuch=1"])
    with pytest.raises(UserInputError, match="use KEY=VALUE"):
        filter_where(runs, ["idh.alpha_dyn"])


def test_the_setup_hash_covers_run_keys_but_not_the_seed_or_names():
    from lab.config.io import config_hash
    from lab.config.presets import resolve

    base = config_hash(resolve("with_aux", "smoke", 0))
    assert config_hash(resolve("with_aux", "smoke", 3)) == base  # another seed: the same setup
    assert config_hash(resolve("with_aux", "smoke", 0, ["run.experiment=mine"])) == base  # a name only
    for setting in ("run.iterations=12", "run.stop_at_tracking=0.5", "run.update_threads=1", "ppo.gamma=0.98"):
        assert config_hash(resolve("with_aux", "smoke", 0, [setting])) != base, setting


def test_profiles_never_mix():
    with pytest.raises(UserInputError, match="mix profiles"):
        one_setup_per_config([_run("baseline", "aaaa1111"), _run("with_aux", "bbbb2222", profile="smoke")])


def test_the_reward_table_reads_each_run_up_to_its_selected_checkpoint():
    from types import SimpleNamespace

    import pandas as pd

    from lab.reporting.report import up_to_selection

    hist = pd.DataFrame({"run_id": ["a"] * 10 + ["b"] * 10, "config": "baseline", "seed": 0,
                         "metric": "episode_sum/tracking_lin_vel", "step": list(range(10)) * 2,
                         "value": [float(v) for v in range(20)]})
    runs = [SimpleNamespace(info=SimpleNamespace(run_id="a"), data=SimpleNamespace(tags={"idh.selected_iteration": "5"})),
            SimpleNamespace(info=SimpleNamespace(run_id="b"), data=SimpleNamespace(tags={}))]
    cut = up_to_selection(hist, runs)
    assert cut[cut.run_id == "a"]["step"].tolist() == [0, 1, 2, 3, 4]  # iteration 5 is step 4
    assert cut[cut.run_id == "b"]["step"].tolist() == list(range(10))  # no selection: the whole history
