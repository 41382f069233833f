"""`lab runs`: the trainings in the MLflow store as a table."""

from __future__ import annotations

from collections import Counter

from lab.store import tracking
from lab.store.half_imports import half_imports
from lab.store.run_record import ADAPTATION_KIND, CONFIG_TAG, KIND_TAG, PROFILE_TAG, SEED_TAG, TEACHER_TAG
from trainers.names import ENV_STEPS_PER_S, episode_sum_key

TRACKING = episode_sum_key("tracking_lin_vel")
HALF_IMPORTED = "HALF-IMPORTED"  # a run an import was cut off writing: no process owns it; `lab results import` repairs it


def list_runs(experiment: str | None = None) -> list[dict]:
    """One dict per training run (newest first): id, config, seed, profile, status, iterations, tracking, and
    ``adaptations``: how many finished adaptations of it are stored (`lab adapt`, for `lab distill`)."""
    c = tracking.client()
    exps = [c.get_experiment_by_name(experiment)] if experiment else c.search_experiments()
    exps = [e for e in exps if e is not None]
    if not exps:
        return []
    runs = c.search_runs([e.experiment_id for e in exps], filter_string="tags.`idh.kind` = 'teacher'",
                         order_by=["attributes.start_time DESC"], max_results=1000)
    names = {e.experiment_id: e.name for e in exps}
    adaptations = Counter(a.data.tags.get(TEACHER_TAG) for a in c.search_runs(
        list(names), filter_string=f"tags.`{KIND_TAG}` = '{ADAPTATION_KIND}' and attributes.status = 'FINISHED'",
        max_results=5000))
    half = {r.info.run_id for r in half_imports(c)}  # left RUNNING by a cut-off import: the next import repairs them
    out = []
    for r in runs:
        iters = max((m.step for m in c.get_metric_history(r.info.run_id, ENV_STEPS_PER_S)), default=-1) + 1
        out.append({"run_id": r.info.run_id, "experiment": names[r.info.experiment_id],
                    "config": r.data.tags.get(CONFIG_TAG, "?"), "seed": r.data.tags.get(SEED_TAG, "?"),
                    "profile": r.data.tags.get(PROFILE_TAG, "?"),
                    "status": HALF_IMPORTED if r.info.run_id in half else r.info.status,
                    "iterations": iters, "tracking_lin_vel": r.data.metrics.get(TRACKING),
                    "adaptations": adaptations[r.info.run_id]})
    return out


def format_runs(rows: list[dict]) -> str:
    head = (f"{'run id':<34}{'config':<10}{'seed':>5}  {'profile':<8}{'status':<14}{'iters':>6}  {'tracking_lin_vel':>16}"
            f"  {'adapted':>7}")
    lines = [head, "-" * len(head)]
    for r in rows:
        track = "-" if r["tracking_lin_vel"] is None else f"{r['tracking_lin_vel']:.3f}"
        lines.append(f"{r['run_id']:<34}{r['config']:<10}{r['seed']:>5}  {r['profile']:<8}{r['status']:<14}"
                     f"{r['iterations']:>6}  {track:>16}  {r['adaptations'] or '-':>7}")
    return "\n".join(lines)
