"""Fetch training-metric histories from MLflow for the reports, cached per finished run.

The cache (``<data>/cache/histories/<run_id>.parquet``) holds a finished run's points; a run that
is still going is always fetched fresh. Output: a long table run_id, config, seed, metric, step, value.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from lab.store import tracking
from lab.config.io import NOT_SETUP_KEYS
from lab.store.paths import data_dir
from lab.store.run_record import CONFIG_HASH_TAG, CONFIG_TAG, PROFILE_TAG, SEED_TAG, SOURCE_RUN_ID
from reports.gait_adjusted import COVARIATES
from trainers.errors import UserInputError

REPORT_METRIC_PREFIXES = ("episode_sum/", "episode/", "perf/", "loss/", "dynamics/", "train/", "gait/")


def select_runs(run_ids: list[str] | None = None, experiment: str | None = None, study: str | None = None) -> list:
    """Finished teacher runs: those named, else those of an experiment/study, else of every experiment."""
    c = tracking.client()
    if run_ids:
        return [tracking.get_run(rid) for rid in run_ids]
    exps = [c.get_experiment_by_name(experiment)] if experiment else c.search_experiments()
    exps = [e for e in exps if e is not None]
    if experiment and not exps:
        raise UserInputError(f"no MLflow experiment {experiment!r}; `lab runs` lists the runs")
    filt = "tags.`idh.kind` = 'teacher' and attributes.status = 'FINISHED'"
    if study:
        filt += f" and tags.`idh.study` = '{study}'"
    return c.search_runs([e.experiment_id for e in exps], filter_string=filt, max_results=5000) if exps else []


def _same(recorded: str | None, wanted: str) -> bool:
    """A recorded param equals a --where value: as numbers when both are, else as text."""
    if recorded is None:
        return False
    try:
        return float(recorded) == float(wanted)
    except ValueError:
        return recorded.strip().lower() == wanted.strip().lower()


def filter_where(runs: list, where: list[str] | tuple[str, ...] = ()) -> list:
    """The runs whose recorded config (MLflow params, e.g. run.iterations) matches every KEY=VALUE of
    ``where``; UserInputError (one line) for a malformed item or a key no run records."""
    for item in where:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UserInputError(f"--where {item!r}: use KEY=VALUE with a config key, e.g. --where run.iterations=400")
        if runs and not any(key in r.data.params for r in runs):
            raise UserInputError(f"--where {key}: no selected run records this key; keys are those of "
                                 f"`lab config show`, e.g. run.iterations or ppo.learning_rate")
        runs = [r for r in runs if _same(r.data.params.get(key), value)]
    return runs


def describe_setup(run) -> str:
    """What a column's runs share, for captions: profile, coefficients and the reading of r_dyn."""
    p, t = run.data.params, run.data.tags
    text = f"profile {t.get(PROFILE_TAG, '?')}"
    if p.get("idh.head", "True") == "True":
        text += f", alpha_dyn {p.get('idh.alpha_dyn', '?')}, w_dyn {p.get('idh.w_dyn', '?')}"
        if "idh.reward_reduce" in p:
            clip = "inside" if p.get("idh.reward_inside_clip") == "True" else "outside"
            dt = " x dt" if p.get("idh.reward_dt") == "True" else ""
            text += f" (r_dyn: {p['idh.reward_reduce']} over joints{dt}, {clip} the clip)"
    return text


def one_setup_per_config(runs: list) -> dict[str, str]:
    """{config: its setup's description}; UserInputError (one line) when the runs of one configuration come
    from more than one setup (config hash without the seed) or the selection mixes profiles."""
    setups: dict[str, dict[str, list]] = {}
    for run in runs:
        config = run.data.tags.get(CONFIG_TAG, "?")
        setups.setdefault(config, {}).setdefault(run.data.tags.get(CONFIG_HASH_TAG, "?"), []).append(run)
    mixed = {c: h for c, h in setups.items() if len(h) > 1}
    if mixed:
        c, by_hash = next(iter(mixed.items()))
        firsts = [rs[0].data.params for rs in by_hash.values()]
        keys = sorted(k for k in set().union(*firsts) - set(NOT_SETUP_KEYS)
                      if len({p.get(k, "(absent)") for p in firsts}) > 1)
        differ = "; ".join(f"{k}: {' / '.join(p.get(k, '(absent)') for p in firsts)}" for k in keys[:4])
        more = f" and {len(keys) - 4} more" if len(keys) > 4 else ""
        pick = f"--where {keys[0]}=VALUE, " if keys else ""
        counts = ", ".join(f"{h[:8]}: {len(rs)} run(s)" for h, rs in by_hash.items())
        raise UserInputError(f"the selected runs of {c} come from {len(by_hash)} setups ({counts}) that differ in "
                             f"{differ or 'their config hash only'}{more}; choose one with {pick}--study or --runs")
    profiles = {run.data.tags.get(PROFILE_TAG, "?") for run in runs}
    if len(profiles) > 1:
        raise UserInputError(f"the selected runs mix profiles ({', '.join(sorted(profiles))}); choose one with "
                             f"--experiment idh-PROFILE, --study or --runs")
    return {c: describe_setup(next(iter(h.values()))[0]) for c, h in setups.items()}


def histories(runs: list) -> pd.DataFrame:
    """Long table of the report metrics of ``runs``."""
    c = tracking.client()
    cache = data_dir() / "cache" / "histories"
    cache.mkdir(parents=True, exist_ok=True)
    frames = []
    for run in runs:
        rid = run.info.run_id
        path = cache / f"{rid}.parquet"
        if run.info.status == "FINISHED" and path.is_file():
            frames.append(pd.read_parquet(path))
            continue
        rows = []
        for key in run.data.metrics:
            if key.startswith(REPORT_METRIC_PREFIXES):
                rows += [(key, m.step, m.value) for m in c.get_metric_history(rid, key)]
        f = pd.DataFrame(rows, columns=["metric", "step", "value"])
        f.insert(0, "seed", int(run.data.tags.get(SEED_TAG, -1)))
        f.insert(0, "config", run.data.tags.get(CONFIG_TAG, "?"))
        f.insert(0, "run_id", rid)
        if run.info.status == "FINISHED":
            f.to_parquet(path, index=False)
        frames.append(f)
    cols = ["run_id", "config", "seed", "metric", "step", "value"]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=cols)


def gait_covariates(runs: list, source=None) -> dict[str, tuple[float, ...]]:
    """{run id: (mean over its logged points of each of ``gait_adjusted.COVARIATES``)} of the runs that logged them
    all (a teacher's end-of-run walk-check, a study student's walk-check at each evaluation seed), keyed by the
    store id and the exported id (a robot log names either); from a results folder's files with ``source``."""
    c = None if source is not None else tracking.client()
    by_id = {r.run_id: r for r in source.runs} if source is not None else {}
    out = {}
    for run in runs:
        rid = run.info.run_id
        if source is not None:
            m = by_id[rid].metrics
            values = [m[m["key"] == k]["value"].to_numpy(float) for k in COVARIATES]
        else:
            values = [np.asarray([p.value for p in c.get_metric_history(rid, k)], float) for k in COVARIATES]
        if all(len(v) for v in values):
            out[rid] = out[run.data.tags.get(SOURCE_RUN_ID, rid)] = tuple(float(v.mean()) for v in values)
    return out
