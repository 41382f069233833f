"""rsl-rl's OnPolicyRunner with atomic checkpoints, resumption at the next iteration, and the env's
curricula: before each iteration's rollout the env and the algorithm hear the iteration
(``begin_iteration``: the env's curricula, the algorithm's noise cap), and a checkpoint stores where the
curricula stand (``curriculum``) so a resumed run continues them (the noise cap is a function of the
iteration alone)."""

from __future__ import annotations

import contextlib
import io
import os
import pickle
import signal
import zipfile
from collections.abc import Callable

import torch

from trainers.atomic import atomic_path
from trainers.errors import UserInputError, first_line
from trainers.rsl_adapter import OnPolicyRunner


def load_weights(path: str, what: str = "checkpoint", writer: str = "`lab train`"):
    """A torch file's contents, unpickled with ``weights_only=True``: tensors, numbers, strings and plain
    containers only, so a crafted file cannot run code (rsl-rl's own ``load`` unpickles anything).
    UserInputError with one line (naming ``what`` and the command that writes such files) for a file that
    is missing, torn or holds anything else."""
    if not os.path.isfile(path):
        raise UserInputError(f"{what} {path} does not exist")
    if not zipfile.is_zipfile(path):  # torch.save writes a zip archive; anything else is torn or foreign
        raise UserInputError(f"{what} {path} cannot be read (not a zip archive); "
                             f"it is truncated or not a torch file")
    try:
        return torch.load(path, weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as exc:
        raise UserInputError(f"{what} {path} holds more than weights and numbers ({first_line(exc)}); "
                             f"refusing to unpickle it: only load files written by {writer}") from None
    except (RuntimeError, EOFError, OSError) as exc:
        raise UserInputError(f"{what} {path} cannot be read ({first_line(exc)}); "
                             f"it is truncated or not a torch file") from None


def read_checkpoint(path: str) -> dict:
    """A `lab train` checkpoint's dict through ``load_weights``; one line for anything else."""
    saved = load_weights(path)
    if not isinstance(saved, dict) or "actor_state_dict" not in saved:
        raise UserInputError(f"checkpoint {path} is not a `lab train` checkpoint (no actor_state_dict)")
    return saved


POLICY_FORMAT = "idh-policy/1"  # an exported policy.pt: the selected checkpoint's actor alone (lab results export)
ACTOR_ONLY = {"actor": True, "iteration": True}  # rsl-rl's load_cfg for a policy without its critic and optimizer
FAULT_ENV = "IDH_FAULT"  # tests only: "PHASE@ITERATION" makes the process SIGKILL itself at that point of save


def fault_point(phase: str, iteration: int) -> None:
    """Die by SIGKILL here when ``$IDH_FAULT`` names this phase and iteration (how tests kill at an exact
    point instead of racing a timer); a no-op otherwise."""
    if os.environ.get(FAULT_ENV) == f"{phase}@{iteration}":
        os.kill(os.getpid(), signal.SIGKILL)


class IDHRunner(OnPolicyRunner):
    # called as on_checkpoint(iteration, path) after every checkpoint is in place (e.g. validation of the
    # checkpoint by the caller, which may end training by raising)
    on_checkpoint: Callable[[int, str], None] | None = None

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # called as f(iteration, timing) after each iteration's metrics went to the log writer, in order (a
        # progress line, a stop rule that raises); timing = rsl-rl's collect_time and learn_time [s]
        self.on_iteration: list[Callable[[int, dict], None]] = []
        # rsl-rl 5.5.1's Logger has no per-iteration hook and prints a 40-line report from Logger.log: this
        # is the one place its log is wrapped (the report is dropped, the hooks run after it)
        self._rsl_log = self.logger.log
        self.logger.log = self._log_iteration

    def _log_iteration(self, *args, **kwargs) -> None:
        with contextlib.redirect_stdout(io.StringIO()):
            self._rsl_log(*args, **kwargs)
        timing = {"collect_time": kwargs["collect_time"], "learn_time": kwargs["learn_time"]}
        for hook in self.on_iteration:
            hook(kwargs["it"], timing)

    def save(self, path: str, infos: dict | None = None) -> None:
        """Flush the iteration's metrics, then write the checkpoint to a temp file and rename it into place:
        a kill at any point leaves either the previous checkpoint (the iteration re-runs; its logged
        metrics are kept, the re-run's dropped) or this one with all its metrics, never a gap or a torn file."""
        it = self.current_learning_iteration
        writer = getattr(self.logger, "writer", None)
        if hasattr(writer, "flush"):
            writer.flush()
        fault_point("metrics_flushed", it)
        saved = self.alg.save()
        saved["iter"] = it
        saved["infos"] = infos
        if hasattr(self.env, "curriculum_state"):
            saved["curriculum"] = self.env.curriculum_state.to_dict()
        with atomic_path(path) as tmp:
            torch.save(saved, tmp)
        fault_point("checkpoint_renamed", it)
        self.logger.save_model(path, it)
        if self.on_checkpoint is not None:
            self.on_checkpoint(it, path)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True, map_location: str | None = None):
        """rsl-rl's load through ``read_checkpoint`` (no arbitrary unpickling); returns the saved dict."""
        saved = read_checkpoint(path)
        if load_cfg is None and "critic_state_dict" not in saved:  # a policy alone (lab results export)
            load_cfg = ACTOR_ONLY
        if self.alg.load(saved, load_cfg, strict):
            self.current_learning_iteration = saved["iter"]
        return saved

    def resume_from(self, path: str, load_cfg: dict | None = None) -> int:
        """Load a checkpoint (what ``load_cfg`` names, rsl-rl's: everything by default) and continue after its
        iteration, its curricula where they stood; return the first iteration to run."""
        saved = self.load(path, load_cfg)
        if "curriculum" in saved and hasattr(self.env, "load_curriculum"):
            self.env.load_curriculum(saved["curriculum"])
        self.current_learning_iteration += 1  # the checkpointed iteration is complete
        return self.current_learning_iteration

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        """rsl-rl's loop, with ``env.begin_iteration(it)`` and ``alg.begin_iteration(it)`` (the noise cap)
        before the rollout of every iteration ``it`` (after the iteration before it is logged: the last of
        ``on_iteration``)."""
        hooks = [h for h in (getattr(self.env, "begin_iteration", None), getattr(self.alg, "begin_iteration", None))
                 if h is not None]
        if not hooks:
            return super().learn(num_learning_iterations, init_at_random_ep_len)

        def begin(iteration: int) -> None:
            for hook in hooks:
                hook(iteration)

        begin(self.current_learning_iteration)

        def advance(it: int, timing: dict) -> None:  # last: after the caller's hooks, as the next rollout begins
            begin(it + 1)

        self.on_iteration.append(advance)
        try:
            super().learn(num_learning_iterations, init_at_random_ep_len)
        finally:
            self.on_iteration.remove(advance)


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
