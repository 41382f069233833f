"""The study's per-run table: each teacher with its student, their verdicts and costs, counted by hand."""

from __future__ import annotations

import math
from types import SimpleNamespace

from lab.reporting.study_rows import study_rows
from reports.study_runs import study_runs_csv, study_runs_markdown


def run(rid, tags, params, metrics=None, start=0, end=None):
    return SimpleNamespace(info=SimpleNamespace(run_id=rid, start_time=start, end_time=end),
                           data=SimpleNamespace(tags=tags, params=params, metrics=metrics or {}))


TEACHER_PARAMS = {"env.num_envs": "768", "ppo.num_steps_per_env": "24"}
# two committed teachers' footfalls (results/cpu-paper: no_aux seed 0, baseline seed 1, their walk.json)
TROT = {"gait/diagonal_contact_corr": 0.79, "gait/lateral_contact_corr": -0.73, "gait/ipsilateral_contact_corr": -0.74}
MIXED = {"gait/diagonal_contact_corr": 0.76, "gait/lateral_contact_corr": 0.30, "gait/ipsilateral_contact_corr": 0.30}
STUDENT_PARAMS = {"distill.iterations": "200", "distill.num_envs": "256", "distill.steps": "24"}


def teachers_and_students():
    walking = run("t" * 32, {"idh.config": "with_aux", "idh.seed": "0", "idh.walks": "yes",
                             "idh.selected_iteration": "281"}, TEACHER_PARAMS, {"walk/seeds_walked": 3.0, **TROT},
                  start=1_000, end=1_000 + 30 * 60_000)
    falling = run("f" * 32, {"idh.config": "baseline", "idh.seed": "3", "idh.walks": "no",
                             "idh.selected_iteration": "361"}, TEACHER_PARAMS, {"walk/seeds_walked": 2.0, **MIXED},
                  start=0, end=45 * 60_000)
    old = run("o" * 32, {"idh.teacher": "t" * 32, "idh.walks": "no"}, STUDENT_PARAMS, start=5, end=10)
    student = run("s" * 32, {"idh.teacher": "t" * 32, "idh.walks": "yes"}, STUDENT_PARAMS,
                  {"walk/seeds_walked": 3.0, "student/tracking_ratio": 0.99}, start=100, end=100 + 12 * 60_000)
    return [walking, falling], [student, old]


def test_each_teacher_gets_its_newest_student_and_the_costs_counted_by_hand():
    teachers, students = teachers_and_students()
    rows = study_rows(teachers, students, {"t" * 32: 281, "f" * 32: 400})
    assert [(r.config, r.seed) for r in rows] == [("baseline", 3), ("with_aux", 0)]  # configuration order, then seed
    falling, walking = rows
    # 400 iterations x 768 robots x 24 steps (the iterations after its selection at 361 were paid for too)
    assert falling.teacher_env_steps == 400 * 768 * 24 == 7_372_800 and falling.iteration == 361
    assert walking.teacher_minutes == 30.0 and falling.teacher_minutes == 45.0
    assert walking.student == "s" * 32  # the later of its two students
    assert walking.student_env_steps == 200 * 256 * 24 == 1_228_800 and walking.student_minutes == 12.0
    assert falling.student == "" and math.isnan(falling.student_minutes)


def test_the_table_marks_a_failure_and_counts_walkers_both_ways():
    teachers, students = teachers_and_students()
    md = study_runs_markdown(study_rows(teachers, students, {"t" * 32: 281, "f" * 32: 400}), (0, 1, 2))
    lines = md.splitlines()
    assert lines[4].startswith("| baseline | 3 | ffffffff | 361 | **no** (2/3) | mixed | 45.0 | 7.37 | not made |")
    assert lines[5] == ("| with_aux | 0 | tttttttt | 281 | yes (3/3) | trot | 30.0 | 5.18 | ssssssss | 200 | yes (3/3) | 99% "
                        "| 12.0 | 1.23 |")
    # 281 x 768 x 24 = 5,179,392 and 400 x 768 x 24 = 7,372,800: 12.55 M of PPO; 1.23 M of DAgger; 75 min = 1.2 h
    assert ("Teachers that walk at evaluation seeds 0, 1, 2: 1 of 2 (1 of them with the paper's trot: footfalls at "
            "evaluation seed 0); students: 1 of 1 made. Wall time 1.2 h of "
            "teachers and 0.2 h of students") in md and "12.6 M env steps of PPO, 1.2 M of distillation (DAgger and the teachers' adaptation before it)." in md
    csv = study_runs_csv(study_rows(teachers[1:], [], {"f" * 32: 400})).splitlines()
    assert csv[1] == f"baseline,3,{'f' * 32},361,no,mixed,45.0,7.37,,,,,,"


def test_a_student_that_validation_stopped_early_counts_the_iterations_it_ran():
    teacher = run("t" * 32, {"idh.config": "no_aux", "idh.seed": "1", "idh.walks": "yes"}, TEACHER_PARAMS)
    early = run("s" * 32, {"idh.teacher": "t" * 32, "idh.walks": "yes"}, STUDENT_PARAMS, {"distill/iterations_run": 80.0})
    (row,) = study_rows([teacher], [early], {"t" * 32: 241})
    assert row.student_env_steps == 80 * 256 * 24 == 491_520  # not its 200 configured iterations


def test_a_students_cost_counts_its_teachers_adaptation_before_dagger():
    teacher = run("t" * 32, {"idh.config": "with_aux", "idh.seed": "0", "idh.walks": "yes"}, TEACHER_PARAMS)
    adapted = run("s" * 32, {"idh.teacher": "t" * 32, "idh.walks": "yes"},
                  {**STUDENT_PARAMS, "distill.iterations": "100", "distill.adapt_iterations": "60",
                   "distill.adapt_critic_iterations": "60", "distill.adapt_envs": "768"},
                  {"distill/adaptation_seconds": 300.0}, start=0, end=3 * 60_000)
    (row,) = study_rows([teacher], [adapted], {"t" * 32: 241})
    # DAgger 100 x 256 x 24 = 614,400, the adaptation (60 + 60) x 768 x the teacher's 24 = 2,211,840
    assert row.student_env_steps == 614_400 + 2_211_840 == 2_826_240
    assert "| ssssssss | 100 (60 + 60) | yes |" in study_runs_markdown([row], (0, 1, 2))
    assert row.student_minutes == 3.0 + 5.0  # the run's 3 minutes and the adaptation's 300 s before it
    as_trained = run("a" * 32, {"idh.teacher": "t" * 32}, {**STUDENT_PARAMS, "distill.adapt_iterations": "0",
                                                           "distill.adapt_critic_iterations": "60", "distill.adapt_envs": "768"})
    (row,) = study_rows([teacher], [as_trained], {"t" * 32: 241})
    assert row.student_env_steps == 200 * 256 * 24  # no adaptation: DAgger's alone


def test_the_summary_counts_adapted_students_whose_runs_did_not_time_their_adaptation():
    teacher = run("t" * 32, {"idh.config": "with_aux", "idh.seed": "0", "idh.walks": "yes"}, TEACHER_PARAMS)
    adapted = {**STUDENT_PARAMS, "distill.iterations": "100", "distill.adapt_iterations": "60",
               "distill.adapt_critic_iterations": "60", "distill.adapt_envs": "768"}
    timed = run("s" * 32, {"idh.teacher": "t" * 32}, adapted, {"distill/adaptation_seconds": 300.0}, start=0, end=3 * 60_000)
    untimed = run("u" * 32, {"idh.teacher": "t" * 32}, adapted, {}, start=0, end=3 * 60_000)
    (row,) = study_rows([teacher], [timed], {"t" * 32: 241})
    assert row.student_adaptation_timed and "leave out" not in study_runs_markdown([row], (0, 1, 2))
    (row,) = study_rows([teacher], [untimed], {"t" * 32: 241})
    assert not row.student_adaptation_timed and row.student_minutes == 3.0  # the run alone
    assert ("on the boxes that ran them; 1 of the 1 students' minutes leave out their teacher's adaptation, which their "
            "runs did not record);") in study_runs_markdown([row], (0, 1, 2))


def test_a_table_read_from_a_results_folder_states_the_folders_size_and_one_from_a_store_does_not():
    teachers, students = teachers_and_students()
    rows = study_rows(teachers, students, {"t" * 32: 281, "f" * 32: 400})
    # 3 runs, 41 files, 142,419,435 B = 142.4 MB (decimal megabytes, as `du --si` counts them)
    md = study_runs_markdown(rows, (0, 1, 2), folder=(3, 41, 142_419_435))
    assert md.rstrip().endswith("adaptation before it). The results folder holds 3 runs in 41 files, 142.4 MB (its manifest.json).")
    assert "results folder holds" not in study_runs_markdown(rows, (0, 1, 2))


def test_a_results_folder_states_the_size_its_files_have_on_disk():
    import os

    from lab.results.read import ResultSet

    folder = os.path.join(os.path.dirname(__file__), "fixtures", "results-mini")
    runs = [d for d in os.listdir(os.path.join(folder, "runs")) if not d.startswith(".")]
    on_disk = [os.path.join(root, f) for root, _, names in os.walk(os.path.join(folder, "runs")) for f in names]
    assert ResultSet(folder).size() == (len(runs), len(on_disk), sum(os.path.getsize(p) for p in on_disk))
