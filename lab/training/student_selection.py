"""Which DAgger iteration is a student's policy (``DaggerConfig.select_checkpoint``), chosen as a teacher's is
(lab/training/checkpoint_selection.py), never on the evaluation seeds that judge it.

- "last": the student after its last iteration.
- "validation": after iteration ``validation_from`` and every ``validation_every``-th one after it (and the
  last), the student as it stands is walk-checked (``check_policy``: the verdict's criteria) at its teacher's
  ``run.validation_seed`` with ``run.validation_robots`` protocol robots at once and the teacher's gait
  rollout (``run.gait_eval_envs`` robots, or ``validation_gait_envs``, ``run.gait_eval_steps`` steps). Its score is the teacher's
  (``checkpoint_selection.score``: protocol robots that track, + 1 for trotting, + 1 for few falls). The
  first iteration that walks there is the student and DAgger stops; when none does, the best-scoring one, of a
  tie the one whose gait rollout fell least (a student's failures are start-up falls), then the latest. The student acts in torch here (``student_policy_for``); the verdict runs its ONNX export.
Why: a student's falls at the evaluation seeds moved by 2-3x between DAgger lengths on one teacher (200 against
300 iterations, BENCHMARKS.md "Students of the walking teachers"), so the length is chosen per student, on
robots that do not judge it; a student that walks early also stops early.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import torch

from lab.config.schema import TrainConfig
from lab.evaluation.walk_check import check_policy
from lab.training.checkpoint_selection import full_score, score
from trainers.student.dagger import Student


def student_policy_for(student: Student) -> Callable:
    """``policy_for(env)`` of a torch student: each robot's window of its last observations, started over
    (``Student.history_fill``) whenever its episode does (its first step, and after a fall), as
    `lab export`'s ONNX policy is run (``lab.evaluation.evaluate.onnx_student``)."""

    def policy_for(env):
        hist = student.new_history(env.num_envs)

        def act(obs):
            o = obs["policy"]
            hist.push(o)
            fresh = torch.nonzero(env.episode_length_buf == 0).flatten()
            if len(fresh):
                hist.reset(fresh, o)
            with torch.no_grad():
                return student(hist.buf.clone())

        return act

    return policy_for


def validate_student(student: Student, teacher_cfg: TrainConfig, gait_envs: int = 0) -> dict:
    """``check_policy`` of the student at the teacher's validation seed and robots (module doc), its gait rollout
    on ``gait_envs`` robots (0: the teacher's ``run.gait_eval_envs``), with its ``score``; torch's global RNG is
    left as it was found (an env's construction draws from it), so a validated distillation trains exactly as an
    unvalidated one up to where it stops."""
    r = teacher_cfg.run
    with torch.random.fork_rng(devices=[]):
        row = check_policy(teacher_cfg, student_policy_for(student), r.validation_seed,
                           r.protocol_eval_steps, gait_envs or r.gait_eval_envs, r.gait_eval_steps,
                           protocol_robots=r.validation_robots)
    return {**row, "score": score(row)}


def is_due(iteration: int, iterations: int, validation_from: int, validation_every: int) -> bool:
    """Whether the student after DAgger iteration ``iteration`` (1-based count) is validated: ``validation_from``,
    every ``validation_every``-th iteration after it, and the last."""
    return iteration == iterations or (iteration >= validation_from
                                       and (iteration - validation_from) % validation_every == 0)


class StudentSelection:
    """The best-scoring validated student so far (a copy of its weights) and whether one walks."""

    def __init__(self, teacher_cfg: TrainConfig):
        self.full = full_score(teacher_cfg)
        self.where = f"seed {teacher_cfg.run.validation_seed}, {teacher_cfg.run.validation_robots} protocol robots"
        self.best: tuple[int, float, int] | None = None  # (score, -falls a robot-minute, iteration)
        self.state: dict | None = None

    def offer(self, iteration: int, row_score: int, student: Student, falls: float = 0.0) -> bool:
        """Record a validated student (``falls``: its gait rollout's falls a robot-minute); True when it walks (the
        full score: DAgger stops). The best is the highest score, then the fewest falls, then the latest."""
        key = (row_score, -falls, iteration)
        if self.best is None or key >= self.best:
            self.best = key
            self.state = copy.deepcopy({"encoder": student.encoder.state_dict(), "trunk": student.trunk.state_dict()})
        return row_score == self.full

    def restore(self, student: Student) -> tuple[int, str]:
        """Load the chosen student's weights into ``student``; (its iteration, the reason)."""
        score_, _, iteration = self.best
        student.encoder.load_state_dict(self.state["encoder"])
        student.trunk.load_state_dict(self.state["trunk"])
        if score_ == self.full:
            return iteration, f"validation: the first DAgger iteration that walks at {self.where}"
        return iteration, (f"validation: none walks at {self.where}; of the best score ({score_} of {self.full}) the "
                           "fewest falls, the latest of a tie")
