"""A study seed's work after its teacher (the study file's ``[student]`` table): the paper's deployed policy and
the robot logs its Table IV is computed from.

For a finished teacher T of configuration C and seed S:
1. its student: the FINISHED student run of T with the study's DAgger settings (``[student] distill``: DaggerConfig
   assignments, lab distill's ``--set``; none: its defaults; ``student_of``), or `lab distill --teacher T` with
   them, tagged into the study;
2. its export, ``<data>/export/<student run>/policy.onnx`` (`lab export`), and its verdict: `lab walk-check
   --policy` at the evaluation seeds, recorded on the student run (tag ``idh.walks``, metrics ``walk/...``);
3. the robot logs of the paper's protocol, ``eval_runs`` runs of ``eval_steps`` policy steps at evaluation
   seeds 0, 1, ...: the student's through onnxruntime (`lab eval --policy`) and the teacher's (`lab eval --run`),
   ``<data>/logs/C_sS_{student,teacher}_eK.parquet``;
4. with the study's ``results`` folder: `lab results export` of the teacher (again: the trial exported it when
   it was trained, before its robot logs existed) and the student (``export_missing``).
Each step is skipped when what it makes exists (the student run, the export, the tag, the log file of that run, the run in
the results folder's manifest with every log of it, under its exported id after `lab results import`): a rerun
of the same `lab sweep`, on this machine or a new one after an import, does exactly the missing work.
"""

from __future__ import annotations

import dataclasses
import os

from lab.store import tracking
from lab.store.paths import data_dir
from lab.store.run_record import CONFIG_TAG, KIND_TAG, SEED_TAG, TEACHER_TAG, WALK_SEEDS_WALKED, WALKS
from lab.sweep.spec import StudySpec
from lab.training.heartbeat import Heartbeat

STUDY_DISTILL_SEED = 0  # the seed of every study student's distillation (lab distill's default)
STUDENT_DEFAULTS = {"distill": [], "eval_runs": 2, "eval_steps": 10000, "check_eval_steps": 1500,
                    "check_gait_envs": 256}


def setting(spec: StudySpec, key: str):
    """A ``[student]`` value of the study file, or its default (STUDENT_DEFAULTS)."""
    return spec.student.get(key, STUDENT_DEFAULTS[key])


def student_of(teacher_id: str, settings: dict[str, object], before: dict[str, object]) -> str | None:
    """The latest FINISHED student run distilled from ``teacher_id`` with exactly ``settings`` (DaggerConfig's
    fields and the distillation ``seed``, each recorded as the run's ``distill.KEY`` param): a student of other
    settings, e.g. of an earlier `lab distill` default, or of another seed, is not a student of this study. A
    field the run has no param for was added to DaggerConfig after it was distilled; ``before`` holds the value
    that does what distillation did before the field (trainers/student/dagger.py's ``unrecorded_settings``),
    which is not always the field's default today. A missing param with no ``before`` value: not this study's student."""
    c = tracking.client()
    exp = c.get_run(teacher_id).info.experiment_id
    runs = c.search_runs([exp], f"tags.`{KIND_TAG}` = 'student' and tags.`{TEACHER_TAG}` = '{teacher_id}' and "
                                "attributes.status = 'FINISHED'", order_by=["attributes.start_time DESC"])
    missing = object()

    def same(run) -> bool:
        recorded = {k: run.data.params.get(f"distill.{k}", before.get(k, missing)) for k in settings}
        return all(v is not missing and str(v) == str(settings[k]) for k, v in recorded.items())

    return next((r.info.run_id for r in runs if same(r)), None)


def _is_log_of(path: str, run) -> bool:
    """Whether the robot log ``path`` exists and was driven by ``run`` (its store or exported id): a log of the
    same name left by an earlier student is not this one's."""
    from lab.store.run_record import exported_id
    from reports.robot_log import read_meta

    return os.path.isfile(path) and read_meta(path).run_id in (run.info.run_id, exported_id(run))


def log_path(config: str, seed: int, policy: str, eval_seed: int) -> str:
    return str(data_dir() / "logs" / f"{config}_s{seed}_{policy}_e{eval_seed}.parquet")


def _record_verdict(student_id: str, rows: list[dict]) -> None:
    """The exported student's walk-check on its run, in one batch: seeds walked, each seed's gait and protocol
    speeds (``walk_check.speed_metrics``; step = the seed), the tag (the teacher's end-of-run check,
    lab/training/checkpoint_selection.py, logs its first seed's gait)."""
    import time

    from lab.evaluation.walk_check import speed_metrics
    from trainers.names import GAIT_PREFIX

    walked = sum(bool(r["walks"]) for r in rows)
    now = int(time.time() * 1000)
    metrics = [tracking.Metric(WALK_SEEDS_WALKED, float(walked), now, 0)]
    metrics += [tracking.Metric(GAIT_PREFIX + key, float(value), now, int(row["seed"])) for row in rows
                for key, value in row["gait"].items() if isinstance(value, (int, float)) and not isinstance(value, bool)]
    metrics += [tracking.Metric(key, value, now, int(row["seed"])) for row in rows
                for key, value in speed_metrics(row).items()]
    c = tracking.client()
    c.log_batch(student_id, metrics=metrics)
    c.set_tag(student_id, WALKS, "yes" if rows and walked == len(rows) else "no")


def run_student_stage(teacher_id: str, spec: StudySpec, tags: dict[str, str], progress: bool = True,
                      heartbeat: Heartbeat | None = None) -> str:
    """Steps 1-4 of the module doc for the finished teacher ``teacher_id``; return the student run id.
    ``heartbeat``: the distillation's progress lines (lab/training/heartbeat.py)."""
    from lab.evaluation.evaluate import evaluate_onnx, evaluate_run
    from lab.evaluation.walk_check import walk_check_onnx
    from lab.training.distill import dagger_config, distill
    from trainers.student.dagger import unrecorded_settings
    from lab.training.export import export
    from reports.robot_log import write

    def say(text: str) -> None:
        if progress:
            print(f"student stage of {teacher_id[:8]}: {text}", flush=True)

    c = tracking.client()
    tags = {k: v for k, v in tags.items() if k != "mlflow.parentRunId"}  # a student's parent is its teacher
    settings = dagger_config(setting(spec, "distill"))
    before = {**unrecorded_settings(), "seed": STUDY_DISTILL_SEED}  # the study distils at one seed
    student = student_of(teacher_id, {**dataclasses.asdict(settings), "seed": STUDY_DISTILL_SEED}, before)
    if student is None:
        say("distilling")
        student = distill(teacher_id, settings, seed=STUDY_DISTILL_SEED, console=False, tags=tags,
                          heartbeat=heartbeat)
    for key, value in tags.items():  # a student found FINISHED (e.g. by `lab distill`) joins the study too
        c.set_tag(student, key, value)
    onnx = os.path.join(data_dir(), "export", student, "policy.onnx")
    if not os.path.isfile(onnx):
        export(student, os.path.dirname(onnx))
    if WALKS not in c.get_run(student).data.tags:
        say("walk-check of the exported student")
        _record_verdict(student, walk_check_onnx(onnx, eval_steps=setting(spec, "check_eval_steps"),
                                                 gait_envs=setting(spec, "check_gait_envs")))
    teacher_run = c.get_run(teacher_id)
    config, seed = teacher_run.data.tags[CONFIG_TAG], int(teacher_run.data.tags[SEED_TAG])
    runs = {"teacher": teacher_run, "student": c.get_run(student)}
    for k in range(setting(spec, "eval_runs")):
        for policy, make in (("teacher", lambda s: evaluate_run(teacher_id, setting(spec, "eval_steps"), s, False)),
                             ("student", lambda s: evaluate_onnx(onnx, setting(spec, "eval_steps"), s, False))):
            path = log_path(config, seed, policy, k)
            if not _is_log_of(path, runs[policy]):
                say(f"robot log {os.path.basename(path)}")
                os.makedirs(os.path.dirname(path), exist_ok=True)
                write(make(k), path)
    export_missing([teacher_id, student], spec, progress)
    _drop_superseded(teacher_run, c.get_run(student), spec, progress)
    return student


def _drop_superseded(teacher_run, student_run, spec: StudySpec, progress: bool) -> None:
    """Remove from the study's results folder the teacher's other students (of earlier DAgger settings, module
    doc): its tables count one student per teacher. Git history keeps them."""
    from lab.results.export import remove_runs, superseded_students
    from lab.store.run_record import exported_id

    if not spec.results:
        return
    old = superseded_students(spec.results, exported_id(teacher_run), exported_id(student_run))
    if old:
        if progress:
            print(f"removing {', '.join(o[:8] for o in old)} from {spec.results}: student(s) of {exported_id(teacher_run)[:8]} "
                  f"with other DAgger settings than the study's (superseded by {exported_id(student_run)[:8]})", flush=True)
        remove_runs(spec.results, old)


def carries_video(spec: StudySpec, seed: int) -> bool:
    """Whether the export of a run of ``seed`` renders its gait GIF (``results_video_steps`` not 0, and ``seed``
    among ``results_video_seeds`` when the study lists them: one GIF per configuration is what a report shows)."""
    return spec.results_video_steps != 0 and (spec.results_video_seeds is None or seed in spec.results_video_seeds)


def export_missing(run_ids: list[str], spec: StudySpec, progress: bool = True, video: bool = True) -> None:
    """`lab results export` of each run the study's ``results`` folder does not yet hold complete (none set:
    nothing): one never exported, or one exported before robot logs of it were made
    (``lab.results.export.is_exported``). A trial exports its teacher as soon as it is trained and again, with
    its robot logs, after the student stage: a session cut off in between loses only the student's work.
    ``video`` False: no gait GIF (``carries_video`` decides otherwise), for an export that a later one replaces."""
    from lab.results.export import export_results, is_exported

    if not spec.results:
        return
    c = tracking.client()
    logs_dirs = [str(data_dir() / "logs")]
    for run_id in run_ids:
        run = c.get_run(run_id)
        if not is_exported(run, spec.results, logs_dirs):
            if progress:
                print(f"exporting {run_id[:8]} to {spec.results}", flush=True)
            steps = spec.results_video_steps
            export_results([run], spec.results, logs_dirs=logs_dirs,
                           video=video and carries_video(spec, int(run.data.tags.get(SEED_TAG, -1))),
                           video_steps=steps if steps > 0 else None)
