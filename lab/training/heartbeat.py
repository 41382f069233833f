"""A long job's progress lines: every line on its console (``console_heartbeat``), or every k-th, prefixed, for a
job run without one (a sweep's trainings and distillations, 20-40 minutes each, would leave the sweep's log silent)."""
from __future__ import annotations

import dataclasses
import sys
from typing import TextIO


@dataclasses.dataclass(frozen=True)
class Heartbeat:
    """The progress line of every ``every``-th iteration (and of the last), each starting with ``prefix``
    (``trial 3 seed 1: ``, so that several workers' lines stay apart), written to ``stream``: the stdout at the
    heartbeat's creation, which a job's own ``redirect_stdout`` (rsl-rl's prints) does not swallow."""

    prefix: str
    every: int
    stream: TextIO = dataclasses.field(default_factory=lambda: sys.stdout)

    def __post_init__(self):
        if self.every < 1:
            raise ValueError(f"Heartbeat.every must be >= 1, got {self.every}")

    def due(self, iteration: int, total: int) -> bool:
        """Whether 0-based ``iteration`` of ``total`` gets a line: (iteration + 1) % every == 0, or the last."""
        return (iteration + 1) % self.every == 0 or iteration + 1 == total

    def say(self, line: str) -> None:
        print(self.prefix + line, file=self.stream, flush=True)


def console_heartbeat() -> Heartbeat:
    """The console's heartbeat: every iteration's line, unprefixed, on the current stdout."""
    return Heartbeat("", 1)
