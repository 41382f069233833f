"""The study's runs, one row per configuration and seed: teacher and student, each one's verdict and cost.

What a reader of a study wants before its averages: which seeds exist, which teachers and students walk at
the evaluation seeds (tag ``idh.walks``, metric ``walk/seeds_walked``), the iteration whose policy is the
teacher, and what each run took. Cost is counted two ways:

- wall minutes: MLflow's run time, end - start, on whichever box ran it with whatever ran beside it; for a student
  plus its teacher's adaptation before its run began (``distill/adaptation_seconds``; students distilled before
  2026-12-24's recording of it count their run alone, and the summary says how many);
- env steps: a teacher's ``iterations x env.num_envs x ppo.num_steps_per_env`` (every iteration trained, the ones
  after its selected checkpoint too); a student's DAgger iterations run (``distill/iterations_run``; its
  ``distill.iterations`` where that was not recorded) ``x distill.num_envs x distill.steps``, plus its teacher's
  adaptation before DAgger, ``(distill.adapt_critic_iterations + distill.adapt_iterations) x distill.adapt_envs x``
  the teacher's ``ppo.num_steps_per_env`` (none where ``distill.adapt_iterations`` is 0 or absent).

The rows are gathered from a store or a results folder by ``lab.reporting.study_rows``; this module renders them.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

from trainers.eval.gait import PAPER_GAIT


@dataclass(frozen=True)
class StudyRow:
    config: str
    seed: int
    teacher: str
    iteration: int | None  # the teacher's policy (selected checkpoint), 1-based; None: the last
    iterations: int  # trained
    teacher_walks: str  # "yes" | "no" | "" (never checked)
    teacher_seeds_walked: float
    teacher_minutes: float
    teacher_env_steps: int
    teacher_footfalls: str = ""  # its footfall pattern at its end-of-run check's first evaluation seed ("": unknown)
    student: str = ""  # "" when none was made
    student_walks: str = ""
    student_seeds_walked: float = math.nan
    student_tracking: float = math.nan  # its protocol tracking over its teacher's
    student_minutes: float = math.nan
    student_env_steps: int = 0  # DAgger's and its teacher's adaptation's
    student_iterations: int = 0  # DAgger iterations run
    student_adaptation: tuple[int, int] = (0, 0)  # its teacher's adaptation: critic, PPO iterations (0, 0: none)
    student_adaptation_timed: bool = True  # False: adapted, but its run did not record the adaptation's seconds


def env_steps(iterations: int, robots: int, steps_per_iteration: int) -> int:
    """Env steps a run collected: iterations x robots x steps per robot and iteration (PPO's rollout, or the
    DAgger iteration's acting steps)."""
    return iterations * robots * steps_per_iteration


def _verdict(walks: str, seeds_walked: float, n_seeds: int) -> str:
    if not walks:
        return "not checked"
    n = "" if math.isnan(seeds_walked) else f" ({int(seeds_walked)}/{n_seeds})"
    return f"**{walks}**{n}" if walks == "no" else walks + n


def _num(v: float, fmt: str) -> str:
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


HEADER = ["Configuration", "Seed", "Teacher", "Policy at iteration", "Teacher walks", "Teacher footfalls", "Teacher min",
          "Teacher env steps (M)", "Student", "Student iterations: DAgger (teacher adaptation)", "Student walks",
          "Student tracking vs teacher", "Student min", "Student env steps (M)"]


def summary(rows: list[StudyRow], eval_seeds: tuple[int, ...]) -> str:
    """One sentence: how many teachers and students walk, and the study's total cost."""
    made = [r for r in rows if r.student]
    walking_t = sum(r.teacher_walks == "yes" for r in rows)
    walking_s = sum(r.student_walks == "yes" for r in made)
    t_min = sum(r.teacher_minutes for r in rows if not math.isnan(r.teacher_minutes))
    s_min = sum(r.student_minutes for r in made if not math.isnan(r.student_minutes))
    untimed = sum(not r.student_adaptation_timed for r in made)
    # a student of an adapted teacher whose run predates distill/adaptation_seconds: its minutes are its run's alone
    untimed_note = (f"; {untimed} of the {len(made)} students' minutes leave out their teacher's adaptation, which "
                    "their runs did not record") if untimed else ""
    trotting = sum(r.teacher_walks == "yes" and r.teacher_footfalls == PAPER_GAIT for r in rows)
    return (f"Teachers that walk at evaluation seeds {', '.join(map(str, eval_seeds))}: {walking_t} of {len(rows)} "
            f"({trotting} of them with the paper's trot: footfalls at evaluation seed {eval_seeds[0]}); students: "
            f"{walking_s} of {len(made)} made. Wall time {t_min / 60:.1f} h of teachers and {s_min / 60:.1f} h of "
            f"students (MLflow run time, on the boxes that ran them{untimed_note}); "
            f"{sum(r.teacher_env_steps for r in rows) / 1e6:.1f} M env steps of PPO, "
            f"{sum(r.student_env_steps for r in made) / 1e6:.1f} M of distillation (DAgger and the "
            "teachers' adaptation before it).")


def _iterations(r: StudyRow) -> str:
    """"100 (60 + 60)": 100 DAgger iterations after 60 of the adapted teacher's critic and 60 of its PPO; "200":
    DAgger on the teacher as trained. Students of one study made with different settings show here."""
    critic, ppo = r.student_adaptation
    return f"{r.student_iterations}" + (f" ({critic} + {ppo})" if ppo else "")


def _cells(r: StudyRow, short: bool, n_seeds: int) -> list[str]:
    ident = (lambda i: i[:8]) if short else (lambda i: i)
    return [r.config, str(r.seed), ident(r.teacher), "" if r.iteration is None else str(r.iteration),
            _verdict(r.teacher_walks, r.teacher_seeds_walked, n_seeds) if short else r.teacher_walks,
            r.teacher_footfalls, _num(r.teacher_minutes, ".1f"), _num(r.teacher_env_steps / 1e6, ".2f"),
            ident(r.student) if r.student else ("not made" if short else ""),
            _iterations(r) if r.student else "",
            (_verdict(r.student_walks, r.student_seeds_walked, n_seeds) if r.student else "") if short else r.student_walks,
            _num(r.student_tracking * 100, ".0f") + ("%" if short and not math.isnan(r.student_tracking) else ""),
            _num(r.student_minutes, ".1f"), _num(r.student_env_steps / 1e6, ".2f") if r.student else ""]


def folder_size(runs: int, files: int, n_bytes: int) -> str:
    """One sentence: what the results folder the rows were read from holds (its manifest's counts; MB = 1e6 B)."""
    return f"The results folder holds {runs} runs in {files} files, {n_bytes / 1e6:.1f} MB (its manifest.json)."


def study_runs_markdown(rows: list[StudyRow], eval_seeds: tuple[int, ...],
                        folder: tuple[int, int, int] | None = None) -> str:
    """The table, then ``summary``; a walk verdict reads "yes (3/3)": the evaluation seeds it walks at. ``folder``:
    (runs, files, bytes) of the results folder read, stated after the summary (``folder_size``)."""
    lines = ["**The study's runs** (one row per configuration and seed; run ids as in the results folder)", "",
             "| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += ["| " + " | ".join(_cells(r, True, len(eval_seeds))) + " |" for r in rows]
    tail = summary(rows, eval_seeds) + ("" if folder is None else " " + folder_size(*folder))
    return "\n".join(lines + ["", tail, ""])


def study_runs_csv(rows: list[StudyRow]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(HEADER)
    w.writerows(_cells(r, False, 0) for r in rows)
    return buf.getvalue()
