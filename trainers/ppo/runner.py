"""rsl-rl's OnPolicyRunner with atomic checkpoints and resumption at the next iteration."""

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
        with atomic_path(path) as tmp:
            torch.save(saved, tmp)
        self.logger.save_model(path, self.current_learning_iteration)

    def resume_from(self, path: str) -> int:
        """Load a checkpoint and continue after its iteration; return the first iteration to run."""
        self.load(path)
        self.current_learning_iteration += 1  # the checkpointed iteration is complete
        return self.current_learning_iteration


def latest_checkpoint(directory: str) -> str | None:
    """The model_<it>.pt with the highest iteration in ``directory``, or None."""
    if not os.path.isdir(directory):
        return None
    found = [(int(f[6:-3]), f) for f in os.listdir(directory)
             if f.startswith("model_") and f.endswith(".pt") and f[6:-3].isdigit()]
    return os.path.join(directory, max(found)[1]) if found else None
