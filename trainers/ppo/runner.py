"""rsl-rl's OnPolicyRunner with atomic checkpoints, resumption at the next iteration, and the env's
curricula: before each iteration's rollout the env hears the iteration (``env.begin_iteration``), and a
checkpoint stores where the curricula stand (``curriculum``) so a resumed run continues them."""

from __future__ import annotations

import os

import torch

from trainers.atomic import atomic_path
from trainers.rsl_adapter import OnPolicyRunner


class IDHRunner(OnPolicyRunner):
    def save(self, path: str, infos: dict | None = None) -> None:
        """Write the checkpoint to a temp file, then rename: a kill never leaves a torn checkpoint."""
        saved = self.alg.save()
        saved["iter"] = self.current_learning_iteration
        saved["infos"] = infos
        if hasattr(self.env, "curriculum_state"):
            saved["curriculum"] = self.env.curriculum_state.to_dict()
        with atomic_path(path) as tmp:
            torch.save(saved, tmp)
        self.logger.save_model(path, self.current_learning_iteration)

    def resume_from(self, path: str) -> int:
        """Load a checkpoint and continue after its iteration; return the first iteration to run."""
        self.load(path)
        saved = torch.load(path, weights_only=False, map_location="cpu")
        if "curriculum" in saved and hasattr(self.env, "load_curriculum"):
            self.env.load_curriculum(saved["curriculum"])
        self.current_learning_iteration += 1  # the checkpointed iteration is complete
        return self.current_learning_iteration

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        """rsl-rl's loop, with ``env.begin_iteration(it)`` before the rollout of every iteration ``it``
        (the per-iteration log call is the hook: it runs once an iteration is complete)."""
        begin = getattr(self.env, "begin_iteration", None)
        if begin is None:
            return super().learn(num_learning_iterations, init_at_random_ep_len)
        begin(self.current_learning_iteration)
        log = self.logger.log

        def log_then_advance(*args, **kwargs):
            log(*args, **kwargs)
            begin(kwargs["it"] + 1)

        self.logger.log = log_then_advance
        try:
            super().learn(num_learning_iterations, init_at_random_ep_len)
        finally:
            self.logger.log = log


def checkpoints(directory: str) -> list[str]:
    """Every model_<it>.pt in ``directory``, by iteration."""
    if not os.path.isdir(directory):
        return []
    found = sorted((int(f[6:-3]), f) for f in os.listdir(directory)
                   if f.startswith("model_") and f.endswith(".pt") and f[6:-3].isdigit())
    return [os.path.join(directory, f) for _, f in found]


def latest_checkpoint(directory: str) -> str | None:
    """The model_<it>.pt with the highest iteration in ``directory``, or None."""
    found = checkpoints(directory)
    return found[-1] if found else None
