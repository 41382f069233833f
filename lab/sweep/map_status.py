"""`lab sweep status` of a coefficient map: each point's seeds done, running and left, walks, its objectives, the
feasible Pareto front so far, and an ETA from the minutes its teachers have taken."""

from __future__ import annotations

import statistics

from lab.config.presets import resolve
from lab.store import tracking
from lab.store.run_record import STUDY_TAG, present_run
from lab.sweep.map_design import OBJECTIVES, map_points, point_of
from lab.sweep.map_trial import find_teacher
from lab.sweep.spec import StudySpec


def _minutes(c, run_id: str) -> tuple[float, str] | None:
    """(MLflow run time in minutes, the study it belongs to: "" none) of a store run."""
    run = c.get_run(run_id)
    if not run.info.end_time:
        return None
    return (run.info.end_time - run.info.start_time) / 60000.0, run.data.tags.get(STUDY_TAG, "")


def map_status(spec: StudySpec, study) -> dict:
    """The map's table (module doc): one row per point, the totals, the Pareto front and the ETA."""
    c = tracking.client()
    rows = {p.label: {"point": p.label, "seeds": list(p.seeds), "done": [], "running": [], "walks": [],
                      "values": []} for p in map_points(spec)}
    own, other, failed = [], [], []
    for t in study.get_trials(deepcopy=False):
        if t.state.name == "FAIL":
            failed.append({"trial": t.number, "state": "FAIL", "failure": t.user_attrs.get("failure")})
        params = t.params or t.system_attrs.get("fixed_params", {})
        if t.user_attrs.get("skipped") or not params:
            continue
        row = rows[point_of(spec, params).label]
        if t.state.name == "COMPLETE":
            row["done"].append(int(params["seed"]))
            row["walks"].append(bool(t.user_attrs.get("walks")))
            row["values"].append(dict(zip(OBJECTIVES, t.values)))
            store_id = present_run(c, t.user_attrs.get("run", ""))
            took = _minutes(c, store_id) if store_id else None
            if took:
                (own if took[1] == spec.name else other).append(took[0])  # the map's own first, else reused
        elif t.state.name == "RUNNING":
            row["running"].append(int(params["seed"]))
    for row in rows.values():
        row["left"] = [s for s in row["seeds"] if s not in row["done"] and s not in row["running"]]
    left = sum(len(r["left"]) for r in rows.values())
    running = sum(len(r["running"]) for r in rows.values())
    to_train = _to_train(spec, rows)
    minutes = own or other
    per = statistics.median(minutes) if minutes else None
    front = [dict(zip(OBJECTIVES, t.values)) | {"params": dict(t.params)} for t in _feasible_front(study)]
    return {"study": spec.name, "kind": "map", "points": list(rows.values()),
            "done": sum(len(r["done"]) for r in rows.values()), "running": running, "left": left,
            "to_train": to_train, "minutes_per_teacher": per,
            "eta_hours": None if per is None else (to_train + running) * per / 60.0,
            "front": front, "trials": failed, "best": None}


def _to_train(spec: StudySpec, rows: dict) -> int:
    """How many of the trials left have no FINISHED teacher to reuse (``map_trial.find_teacher``): the ETA's work."""
    points = {p.label: p for p in map_points(spec)}
    return sum(find_teacher(spec, resolve(points[r["point"]].config, spec.profile, s,
                                          list(spec.overrides) + list(points[r["point"]].overrides)))[0] is None
               for r in rows.values() for s in r["left"])


def _feasible_front(study) -> list:
    """The Pareto front of the walking (feasible) complete trials, on every objective."""
    import optuna

    try:
        return study.best_trials  # Optuna keeps the constraint-satisfying trials only where constraints are stored
    except (RuntimeError, ValueError, optuna.exceptions.OptunaError):
        return []


def format_map_status(s: dict) -> str:
    """One line per point: seeds done / running / left, walks, mean torque rate and tracking error; totals, ETA."""
    cells = []
    for r in s["points"]:
        mean = {k: statistics.fmean(v[k] for v in r["values"]) for k in ("torque_rate_rms", "tracking_error_rms")} \
            if r["values"] else None
        cells.append([r["point"], ",".join(map(str, r["done"])) or "-", ",".join(map(str, r["running"])) or "-",
                      ",".join(map(str, r["left"])) or "-", f"{sum(r['walks'])}/{len(r['walks'])}" if r["walks"] else "-",
                      f"{mean['torque_rate_rms']:.1f}" if mean else "-", f"{mean['tracking_error_rms']:.3f}" if mean else "-"])
    head = ["point", "seeds done", "running", "left", "walk", "torque rate", "track err"]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *cells)]
    lines = [f"study {s['study']} (coefficient map)"]
    for row in [head, *cells]:
        lines.append("  ".join(f"{x:<{w}}" if i < 5 else f"{x:>{w}}" for i, (x, w) in enumerate(zip(row, widths))))
    eta = ("ETA: unknown (no teacher of the map has finished)" if s["eta_hours"] is None else
           f"ETA: {s['eta_hours']:.1f} h ({s['to_train'] + s['running']} teachers to train x "
           f"{s['minutes_per_teacher']:.0f} min, the median MLflow run time of its teachers so far; "
           f"{s['left'] - s['to_train']} left are reused)")
    lines += [f"teachers: {s['done']} done, {s['running']} running, {s['left']} left; {eta}",
              f"Pareto front (walking teachers, all objectives): {len(s['front'])} teacher(s)"]
    return "\n".join(lines)
