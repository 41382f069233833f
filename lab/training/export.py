"""`lab export --run STUDENT_RUN --out DIR`: the student (history encoder + policy, no ID head) as ONNX.

Writes DIR/policy.onnx (input ``obs_history`` (R, T, n_o) oldest first, output ``actions`` (R, 12), for any
number of robots R >= 1)
and DIR/policy.json: observation layout and scales, joint order, default pose, action scale, rates,
history length, and the runs it came from.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import tempfile

import torch
import torch.nn as nn

from lab.store import tracking
from lab.evaluation.policies import load_policy
from lab.store.run_record import KIND_TAG, TEACHER_TAG
from trainers.env import observations as L
from trainers.errors import UserInputError, first_line
from trainers.ppo.idh_actor import ExportedTeacher, action_rows
from trainers.ppo.runner import load_weights
from trainers.robot import constants as C
from trainers.student.dagger import Student

# torch's ONNX exporter warns once per torchvision op it could register ("torchvision is not installed. Skipping
# torchvision::nms"): four lines a student, logged through a handler that holds the process's stderr, so they reach
# a sweep's log past redirect_stderr. The student uses no torchvision op.
_ONNX_REGISTRATION_LOGGER = "torch.onnx._internal.exporter._registration"


@contextlib.contextmanager
def _quiet_onnx_exporter():
    """Silence the exporter: its stdout/stderr prints and its registration logger's warnings."""
    log = logging.getLogger(_ONNX_REGISTRATION_LOGGER)
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        log.setLevel(level)


class ExportedStudent(nn.Module):
    """Deterministic actions from the observation history; the ID head's rows are cut away."""

    def __init__(self, student: Student):
        super().__init__()
        trimmed = ExportedTeacher(student.teacher)
        self.encoder = student.encoder
        self.obs_normalizer, self.out = trimmed.obs_normalizer, trimmed.deterministic_output
        self.mlp = action_rows(student.trunk, student.teacher.num_action_params)
        self.normalize_history = student.normalize_history

    def forward(self, obs_history: torch.Tensor) -> torch.Tensor:
        """Student.forward with the trimmed trunk: l_hat = eta(n(h)), a = pi([n(o_t), l_hat])."""
        latent = self.encoder(self.obs_normalizer(obs_history) if self.normalize_history else obs_history)
        return self.out(self.mlp(torch.cat([self.obs_normalizer(obs_history[:, -1]), latent], dim=-1)))


def load_student(run_id: str) -> tuple[Student, object, str]:
    """(student with trained encoder, teacher config, teacher run id) of a `lab distill` run."""
    c = tracking.client()
    run = tracking.get_run(run_id)
    if run.data.tags.get(KIND_TAG) != "student":
        raise UserInputError(f"run {run_id!r} is not a student run; make one with `lab distill --teacher RUN_ID`")
    teacher_run = run.data.tags[TEACHER_TAG]
    with tempfile.TemporaryDirectory(prefix="idh-export-") as tmp:
        blob = load_weights(c.download_artifacts(run_id, "student/encoder.pt", tmp), "student encoder", "`lab distill`")
    if not isinstance(blob, dict) or not {"state_dict", "history"} <= set(blob):
        raise UserInputError(f"run {run_id!r}: its student/encoder.pt is not a `lab distill` encoder")
    with contextlib.redirect_stdout(io.StringIO()):
        _, _, cfg, runner = load_policy(teacher_run, 1)
    # encoders of format idh-student/1 were trained on the raw history (no normalize_history key)
    student = Student(runner.alg.get_policy(), int(blob["history"]), bool(blob.get("normalize_history", False)),
                      history_fill=str(blob.get("history_fill", "repeat")))  # encoders before history_fill: repeat
    try:
        student.encoder.load_state_dict(blob["state_dict"])
        if "trunk_state_dict" in blob:  # train_trunk or adapt_iterations: that trunk, not the teacher run's
            student.trunk.load_state_dict(blob["trunk_state_dict"])
    except (RuntimeError, TypeError, AttributeError) as exc:
        raise UserInputError(f"run {run_id!r}: its student/encoder.pt does not fit its teacher's networks "
                             f"({first_line(exc, 100)})") from None
    student.eval()
    return student, cfg, teacher_run


def export(run_id: str, out_dir: str) -> dict:
    student, cfg, teacher_run = load_student(run_id)
    model = ExportedStudent(student).eval()
    T, n_o = student.encoder.history, student.encoder.num_obs
    os.makedirs(out_dir, exist_ok=True)
    onnx_path = os.path.join(out_dir, "policy.onnx")
    with _quiet_onnx_exporter():
        torch.onnx.export(model, (torch.zeros(2, T, n_o),), onnx_path, export_params=True, opset_version=18,
                          input_names=["obs_history"], output_names=["actions"],
                          dynamic_shapes=({0: torch.export.Dim("robots", min=1, max=65536)},))
    s = cfg.env.obs_scales
    meta = {
        "format": "idh-student-policy/1", "student_run": run_id, "teacher_run": teacher_run,
        "configuration": cfg.run.config, "inputs": {"obs_history": ["robots", T, n_o]}, "outputs": {"actions": ["robots", 12]},
        "history_length": T, "observation_layout": [list(x) for x in L.POLICY_LAYOUT],
        # a robot's window at its start (trainers/student/dagger.py History): "repeat" its first observation in
        # every row, "zeros" zero rows before it; a policy.json without the key is "repeat"
        "history_fill": student.history_fill,
        "obs_scales": {"dof_pos": s.dof_pos, "dof_vel": s.dof_vel, "lin_vel_command": s.lin_vel,
                       "ang_vel_command": s.ang_vel},
        "joint_order": list(C.JOINT_NAMES), "default_joint_pos": [C.DEFAULT_JOINT_POS[j] for j in C.JOINT_NAMES],
        "action_scale": cfg.env.robot.action_scale, "policy_rate_hz": 1.0 / cfg.env.dt,
        "physics_rate_hz": 1.0 / cfg.env.sim.timestep,
        "q_des": "default_joint_pos + action_scale * actions",
    }
    with open(os.path.join(out_dir, "policy.json"), "w") as f:
        json.dump(meta, f, indent=2)
    return meta
