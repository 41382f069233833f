"""A coefficient map (a study file of ``kind = "map"``; ``spec`` below is its lab/sweep/spec.py StudySpec, which
checks its points with ``map_points``): its points, one Optuna trial per (point, seed), the
objectives each teacher is scored on and the walking constraint.

A point is a table of the study file's ``points``: ``{alpha_dyn = A, w_dyn = W}`` trains ``base_config`` with
those ID-head coefficients (``--set idh.alpha_dyn=A --set idh.w_dyn=W``), ``{config = "baseline"}`` a named
configuration as it is (the baseline: no head, w_dyn = 0, the map's reference). A point may list its own ``seeds``
(the paper study's points carry its five); else the study's ``seeds``. A trial is one teacher: its params are
alpha_dyn, w_dyn, head and seed (fixed when queued), its values the objectives below from its robot log, and its
constraint whether it walks (``Trial.set_constraint``: a teacher that does not walk is infeasible, never on the
front however it scores).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lab.config.presets import CONFIGURATIONS
from reports.coefficient_map import METRICS
from trainers.errors import UserInputError

# what a teacher is scored on (all minimized), from its robot log of the paper's protocol: Table IV's effort rows
# and the planar speed error (reports/coefficient_map.py, METRICS)
OBJECTIVES = tuple(METRICS)
POINT_KEYS = ("config", "alpha_dyn", "w_dyn", "seeds")
WALKS_CONSTRAINT = "walks"  # a trial's Optuna constraint (Trial.set_constraint): 0 walks (feasible), 1 does not


@dataclass(frozen=True)
class MapPoint:
    config: str  # the configuration trained: base_config with coefficients, or a named one as it is
    alpha_dyn: float
    w_dyn: float
    head: bool
    seeds: tuple[int, ...]
    overrides: tuple[str, ...]  # the --set that make it (none for a named configuration)

    @property
    def label(self) -> str:
        return "baseline (no head)" if not self.head else f"alpha {self.alpha_dyn:g}, w {self.w_dyn:g}"

    def params(self, seed: int) -> dict:
        return {"alpha_dyn": self.alpha_dyn, "w_dyn": self.w_dyn, "head": self.head, "seed": seed}


def _number(value, where: str, key: str) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise UserInputError(f"{where}: {key} must be a number, got {value!r}")
    return float(value)


def map_points(spec) -> list[MapPoint]:
    """The study's points, checked: one line naming the first that is not right."""
    if not spec.points:
        raise UserInputError(f"study file {spec.path}: a map needs points, e.g. points = [{{alpha_dyn = 0.0, "
                             f"w_dyn = -0.01}}]")
    out, seen = [], set()
    for i, raw in enumerate(spec.points):
        where = f"study file {spec.path}: points[{i}]"
        if not isinstance(raw, dict):
            raise UserInputError(f"{where} must be a table {{alpha_dyn = A, w_dyn = W}} or {{config = NAME}}, "
                                 f"got {raw!r}")
        unknown = sorted(set(raw) - set(POINT_KEYS))
        if unknown:
            raise UserInputError(f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(POINT_KEYS)}")
        seeds = raw.get("seeds", spec.seeds)
        if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and not isinstance(s, bool)
                                                               for s in seeds) or len(set(seeds)) != len(seeds):
            raise UserInputError(f"{where}: seeds must be a non-empty list of distinct integers, got {seeds!r}")
        if "config" in raw:
            if set(raw) & {"alpha_dyn", "w_dyn"}:
                raise UserInputError(f"{where}: give config = NAME or alpha_dyn and w_dyn, not both")
            if raw["config"] not in CONFIGURATIONS:
                raise UserInputError(f"{where}: unknown configuration {raw['config']!r}; choose one of "
                                     f"{', '.join(CONFIGURATIONS)}")
            c = CONFIGURATIONS[raw["config"]]
            point = MapPoint(raw["config"], c["alpha_dyn"], c["w_dyn"], c["head"], tuple(seeds), ())
        else:
            missing = [k for k in ("alpha_dyn", "w_dyn") if k not in raw]
            if missing:
                raise UserInputError(f"{where}: missing {', '.join(missing)}")
            alpha, w = _number(raw["alpha_dyn"], where, "alpha_dyn"), _number(raw["w_dyn"], where, "w_dyn")
            if alpha < 0 or w > 0:
                raise UserInputError(f"{where}: alpha_dyn must be >= 0 and w_dyn <= 0 (a penalty), got {alpha:g}, "
                                     f"{w:g}")
            point = MapPoint(spec.base_config, alpha, w, True, tuple(seeds),
                             (f"idh.alpha_dyn={alpha!r}", f"idh.w_dyn={w!r}"))
        key = (point.alpha_dyn, point.w_dyn, point.head)
        if key in seen:
            raise UserInputError(f"{where}: the point {point.label} is listed twice")
        seen.add(key)
        out.append(point)
    return out


def map_trials(spec) -> list[tuple[MapPoint, int]]:
    """Every (point, seed) of the map, seed by seed (each point's lowest seed first): a map cut short has one
    seed of every point before it has two of any."""
    points = map_points(spec)
    depth = max(len(p.seeds) for p in points)
    return [(p, p.seeds[k]) for k in range(depth) for p in points if k < len(p.seeds)]


def point_of(spec, params: dict) -> MapPoint:
    """The map point whose coefficients ``params`` (a trial's) name."""
    for p in map_points(spec):
        if (p.alpha_dyn, p.w_dyn, p.head) == (float(params["alpha_dyn"]), float(params["w_dyn"]), bool(params["head"])):
            return p
    raise UserInputError(f"study {spec.name}: no point alpha_dyn {params['alpha_dyn']}, w_dyn {params['w_dyn']} in "
                         f"{spec.path} (the file changed under a running study?)")


def suggest_point(trial, spec) -> tuple[MapPoint, int]:
    """The (point, seed) a queued trial was given (its fixed params), as Optuna params of the map's space."""
    points = map_points(spec)
    seeds = [s for p in points for s in p.seeds]
    params = {"alpha_dyn": trial.suggest_float("alpha_dyn", 0.0, max(p.alpha_dyn for p in points) or 1.0),
              "w_dyn": trial.suggest_float("w_dyn", min(p.w_dyn for p in points) or -1.0, 0.0),
              "head": trial.suggest_categorical("head", [True, False]),
              "seed": trial.suggest_int("seed", min(seeds), max(seeds))}
    return point_of(spec, params), int(params["seed"])


def set_walks(trial, walks: bool) -> None:
    """A map trial's constraint: feasible (0) when its teacher walks, infeasible (1) when not."""
    trial.set_constraint(WALKS_CONSTRAINT, 0.0 if walks else 1.0)
