"""What a trial trains and how it scores: its point in the space, the points to pre-flight, the score."""

from __future__ import annotations

import hashlib
import json
import math

from lab.store import tracking
from lab.store.run_record import CONFIG_TAG
from lab.sweep.spec import EFFICIENCY_TERMS, SPACE_DEFAULTS, StudySpec
from reports.paper_values import CONVERGED_WINDOW
from trainers.errors import UserInputError
from trainers.names import episode_sum_key

def suggest(trial, spec: StudySpec) -> dict:
    """The trial's configuration name and ID-head coefficients."""
    if spec.kind == "grid":
        return {"config": trial.suggest_categorical("config", spec.points)}
    space = spec.space
    a_lo, a_hi = space.get("alpha_dyn", SPACE_DEFAULTS["alpha_dyn"])
    w_lo, w_hi = space.get("w_dyn", SPACE_DEFAULTS["w_dyn"])
    alpha = 0.0
    if not space.get("alpha_zero_share", True) or trial.suggest_categorical("alpha_mode", ["zero", "log"]) == "log":
        alpha = trial.suggest_float("alpha_dyn", a_lo, a_hi, log=True)
    w = -trial.suggest_float("neg_w_dyn", -w_hi, -w_lo, log=True)
    return {"config": spec.base_config, "alpha_dyn": alpha, "w_dyn": w}


def check_points(spec: StudySpec) -> None:
    """Resolve every configuration the study can train, with its --set: each grid point, or a search's base
    configuration at the corners of its space (and alpha_dyn = 0 where it samples zero); check the robot files
    once. UserInputError with one line naming the study and the configuration."""
    from lab.config.presets import resolve

    if spec.kind == "grid":
        points = [(p, []) for p in spec.points]
    elif spec.kind == "map":
        from lab.sweep.map_design import map_points  # a map study's module; it imports presets (torch) too

        points = [(p.config, list(p.overrides)) for p in map_points(spec)]
    else:
        space = spec.space
        alphas = ([0.0] if space.get("alpha_zero_share", True) else []) + list(space.get("alpha_dyn", SPACE_DEFAULTS["alpha_dyn"]))
        points = [(spec.base_config, [f"idh.alpha_dyn={a}", f"idh.w_dyn={w}"])
                  for a in alphas for w in space.get("w_dyn", SPACE_DEFAULTS["w_dyn"])]
    cfg = None
    for config, coefficients in points:
        try:
            cfg = resolve(config, spec.profile, spec.seeds[0], list(spec.overrides) + coefficients)
        except UserInputError as exc:
            raise UserInputError(f"study {spec.name} ({config}): {exc}") from None
    if cfg is not None:
        cfg.env.check_files()
    if spec.student is not None:  # the distillation settings, as `lab distill --set` would refuse them
        from lab.training.distill import dagger_config

        try:
            dagger_config(spec.student.get("distill", [])).check()
        except UserInputError as exc:
            raise UserInputError(f"study {spec.name} [student] distill: {exc}") from None


def params_hash(spec: StudySpec, point: dict) -> str:
    return hashlib.sha256(json.dumps({"study": spec.name, **point}, sort_keys=True).encode()).hexdigest()[:16]


def _seed_metrics(run_id: str, last_k: int, terms: list[str]) -> dict[str, float]:
    c = tracking.client()
    out = {}
    for term in ["tracking_lin_vel", *terms]:
        hist = sorted(c.get_metric_history(run_id, episode_sum_key(term)), key=lambda m: m.step)[-last_k:]
        out[term] = sum(m.value for m in hist) / len(hist) if hist else math.nan
    return out


def score(metrics: list[dict[str, float]], spec: StudySpec, baseline_tracking: float) -> float:
    """efficiency - 1000 * max(0, (1 - tol) * baseline_tracking - tracking), means over the seeds given."""
    obj = spec.objective
    terms = obj.get("efficiency_terms", EFFICIENCY_TERMS)
    efficiency = sum(sum(m[t] for t in terms) for m in metrics) / len(metrics)
    tracking_mean = sum(m["tracking_lin_vel"] for m in metrics) / len(metrics)
    shortfall = max(0.0, (1 - float(obj.get("tracking_tolerance", 0.05))) * baseline_tracking - tracking_mean)
    return efficiency - 1000.0 * shortfall


def baseline_tracking(spec: StudySpec) -> float:
    value = spec.objective.get("baseline_tracking", "auto")
    if value != "auto":
        return float(value)
    c = tracking.client()
    exp = c.get_experiment_by_name(spec.experiment)
    runs = c.search_runs([exp.experiment_id], f"tags.`{CONFIG_TAG}` = 'baseline' and attributes.status = 'FINISHED'") \
        if exp else []
    if not runs:
        raise UserInputError(f"study {spec.name}: baseline_tracking = \"auto\" needs finished baseline runs of profile "
                             f"{spec.profile}; run `make baseline PROFILE={spec.profile}` first or set a number")
    last_k = int(spec.objective.get("last_k", CONVERGED_WINDOW))
    vals = [_seed_metrics(r.info.run_id, last_k, [])["tracking_lin_vel"] for r in runs]
    return sum(vals) / len(vals)
