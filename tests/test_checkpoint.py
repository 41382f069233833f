"""Checkpoints load through one loader that unpickles weights and numbers only (no code from a file)."""

from __future__ import annotations

import contextlib
import io
import os

import pytest
import torch

from lab.config.presets import resolve
from lab.config.rsl import to_rsl_rl
from trainers.env.go2_env import GO2Env
from trainers.errors import UserInputError
from trainers.ppo.runner import IDHRunner, read_checkpoint


class _Payload:
    """Unpickling this object would run a shell command that creates ``marker``."""

    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def _runner():
    cfg = resolve("with_aux", "smoke", 0)
    with contextlib.redirect_stdout(io.StringIO()):
        return IDHRunner(GO2Env(cfg.env), to_rsl_rl(cfg), log_dir=None)


def test_a_crafted_checkpoint_is_refused_and_runs_nothing(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "model_99.pt"
    torch.save({"actor_state_dict": {}, "e": _Payload(str(marker))}, path)
    runner = _runner()
    with pytest.raises(UserInputError, match="refusing to unpickle") as err:
        runner.load(str(path))
    assert "\n" not in str(err.value)
    assert not marker.exists()


def test_a_saved_checkpoint_round_trips_with_its_curriculum(tmp_path):
    runner = _runner()
    runner.env.begin_iteration(4)
    runner.current_learning_iteration = 4
    path = str(tmp_path / "model_4.pt")
    runner.save(path)
    saved = read_checkpoint(path)
    assert saved["iter"] == 4 and saved["curriculum"] == {"iteration": 4, "command_scale": 1.0}
    other = _runner()
    assert other.resume_from(path) == 5
    for a, b in zip(runner.alg.get_policy().parameters(), other.alg.get_policy().parameters()):
        torch.testing.assert_close(a, b)
    assert other.env.curriculum_state.iteration == 4


@pytest.mark.parametrize("content, needle", [(b"", "cannot be read"), (b"not a zip file at all", "cannot be read")])
def test_torn_or_foreign_files_are_one_line(tmp_path, content, needle):
    path = tmp_path / "model_1.pt"
    path.write_bytes(content)
    with pytest.raises(UserInputError, match=needle):
        read_checkpoint(str(path))
    torch.save({"weights": torch.zeros(2)}, path)
    with pytest.raises(UserInputError, match="no actor_state_dict"):
        read_checkpoint(str(path))


def test_a_long_error_is_cut_at_a_word_not_inside_one():
    from trainers.errors import first_line

    long = RuntimeError("PytorchStreamReader failed reading zip archive: failed finding central directory " * 3 + "\nmore")
    line = first_line(long)
    assert len(line) <= 164 and line.endswith(" ...") and line[:-4] == line[:-4].rstrip()
    assert long.args[0].startswith(line[:-4])  # a prefix of the first line, ending where a word ends
    assert long.args[0][len(line) - 4] == " "
    assert first_line(RuntimeError("\x1b[31mshort\x1b[0m")) == "short" and first_line(RuntimeError()) == "RuntimeError"
