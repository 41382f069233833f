"""The rows of ``reports.study_runs`` from the report's teachers: each one's student, verdicts and cost."""

from __future__ import annotations

import math

from lab.store import tracking
from trainers.eval.gait import footfalls_of
from trainers.names import GAIT_PREFIX
from lab.store.run_record import (ADAPTATION_SECONDS, CONFIG_TAG, ITERATIONS_RUN, KIND_TAG, SEED_TAG, SELECTED_ITERATION, TEACHER_TAG, TRACKING_RATIO,
                                  WALK_SEEDS_WALKED, WALKS)
from reports.real_robot import CONFIG_LABELS
from reports.study_runs import StudyRow, env_steps


def store_students(teacher_ids: set[str]) -> list:
    """The store's finished students of ``teacher_ids`` (MLflow runs)."""
    c = tracking.client()
    exps = [e.experiment_id for e in c.search_experiments()]
    found = c.search_runs(exps, filter_string=f"tags.`{KIND_TAG}` = 'student' and attributes.status = 'FINISHED'",
                          max_results=5000) if exps else []
    return [s for s in found if s.data.tags.get(TEACHER_TAG) in teacher_ids]


def _minutes(run) -> float:
    start, end = getattr(run.info, "start_time", None), getattr(run.info, "end_time", None)
    return (end - start) / 60000.0 if start is not None and end is not None else math.nan


def _footfalls(run) -> str:
    """A teacher's footfall pattern from its end-of-run check's gait (``gait/*_contact_corr``; "" without them)."""
    gait = {k[len(GAIT_PREFIX):]: v for k, v in run.data.metrics.items() if k.startswith(GAIT_PREFIX)}
    return footfalls_of(gait) if "diagonal_contact_corr" in gait else ""


def _int(run, key: str) -> int:
    return int(float(run.data.params[key]))


def _student_iterations(run) -> int:
    """DAgger iterations a student ran: ``distill/iterations_run`` (validation may stop it early), else (a student
    distilled before that metric existed) its ``distill.iterations``."""
    ran = run.data.metrics.get(ITERATIONS_RUN)
    return int(ran) if ran is not None else _int(run, "distill.iterations")


def _adaptation(student) -> tuple[int, int]:
    """(critic, PPO) iterations of the teacher's adaptation before ``student``'s DAgger (lab distill's
    adapt_teacher); (0, 0) for none (``distill.adapt_iterations`` 0, or a student older than the field)."""
    p = student.data.params
    ppo = int(float(p.get("distill.adapt_iterations", 0)))
    return (int(float(p["distill.adapt_critic_iterations"])), ppo) if ppo else (0, 0)


def study_rows(teachers: list, students: list, iterations: dict[str, int]) -> list[StudyRow]:
    """One row per teacher, in the report's configuration order and by seed, with its student: the run tagged
    ``idh.teacher`` = its id (of several, the latest started). ``iterations``: run id -> iterations trained."""
    newest = {}
    for s in sorted(students, key=lambda r: getattr(r.info, "start_time", 0) or 0):
        newest[s.data.tags.get(TEACHER_TAG)] = s
    rank = {c: i for i, c in enumerate(CONFIG_LABELS)}
    rows = []
    for t in sorted(teachers, key=lambda r: (rank.get(r.data.tags.get(CONFIG_TAG), len(rank)),
                                             int(r.data.tags.get(SEED_TAG, -1)))):
        tags, rid = t.data.tags, t.info.run_id
        n = iterations.get(rid, 0)
        row = dict(config=tags.get(CONFIG_TAG, "?"), seed=int(tags.get(SEED_TAG, -1)), teacher=rid,
                   iteration=int(tags[SELECTED_ITERATION]) if SELECTED_ITERATION in tags else None, iterations=n,
                   teacher_walks=tags.get(WALKS, ""),
                   teacher_seeds_walked=t.data.metrics.get(WALK_SEEDS_WALKED, math.nan), teacher_minutes=_minutes(t),
                   teacher_env_steps=env_steps(n, _int(t, "env.num_envs"), _int(t, "ppo.num_steps_per_env")),
                   teacher_footfalls=_footfalls(t))
        s = newest.get(rid)
        if s is not None:
            dagger, (critic, ppo) = _student_iterations(s), _adaptation(s)
            # the adaptation's rollouts: its critic's and PPO's iterations x distill.adapt_envs x the teacher's steps
            adapting = env_steps(critic + ppo, _int(s, "distill.adapt_envs"), _int(t, "ppo.num_steps_per_env")) if ppo else 0
            row.update(student=s.info.run_id, student_walks=s.data.tags.get(WALKS, ""),
                       student_seeds_walked=s.data.metrics.get(WALK_SEEDS_WALKED, math.nan),
                       student_tracking=s.data.metrics.get(TRACKING_RATIO, math.nan),
                       student_minutes=_minutes(s) + s.data.metrics.get(ADAPTATION_SECONDS, 0.0) / 60.0,
                       student_env_steps=env_steps(dagger, _int(s, "distill.num_envs"), _int(s, "distill.steps")) + adapting,
                       student_iterations=dagger, student_adaptation=(critic, ppo),
                       student_adaptation_timed=not ppo or ADAPTATION_SECONDS in s.data.metrics)
        rows.append(StudyRow(**row))
    return rows
