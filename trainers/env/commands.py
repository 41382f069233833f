"""Velocity commands (vx, vy, wz) in the base frame: legged_gym-style random draws, or the paper's protocol."""

from __future__ import annotations

import numpy as np

from trainers.env.config import CommandConfig
from trainers.errors import UserInputError


class CommandGenerator:
    """Per-env commands (N, 3), resampled on a timer (``ranges``) or following a schedule (``protocol``)."""

    def __init__(self, cfg: CommandConfig, num_envs: int, dt: float, rng: np.random.Generator):
        self.cfg, self.dt, self.rng = cfg, dt, rng
        self.commands = np.zeros((num_envs, 3))
        self.scale = 1.0  # command curriculum: the ranges' share used by later draws (trainers/env/curriculum.py)
        self.steps = np.zeros(num_envs, dtype=np.int64)  # policy steps since the env's episode start
        if cfg.mode == "protocol":
            durations = np.array([seg[0] for seg in cfg.protocol])
            if (durations <= 0).any():
                raise UserInputError("commands.protocol durations must be > 0")
            self._ends = np.cumsum(durations)
            self._values = np.array([seg[1:] for seg in cfg.protocol], dtype=float)

    def _draw(self, n: int) -> np.ndarray:
        c, s = self.cfg, self.scale
        cmd = np.stack([self.rng.uniform(*c.lin_vel_x, n), self.rng.uniform(*c.lin_vel_y, n),
                        self.rng.uniform(*c.ang_vel_yaw, n)], axis=1) * s
        small = np.linalg.norm(cmd[:, :2], axis=1) < c.small_to_zero
        cmd[small, :2] = 0.0
        if c.standing_fraction > 0:
            cmd[self.rng.uniform(size=n) < c.standing_fraction] = 0.0
        return cmd

    def _protocol(self, steps: np.ndarray) -> np.ndarray:
        # segment boundaries in whole policy steps, so 5 s at 50 Hz is exactly step 250
        ends = np.round(self._ends / self.dt).astype(np.int64)
        phase = np.mod(steps, ends[-1])
        return self._values[np.searchsorted(ends, phase, side="right")]

    def reset(self, ids: np.ndarray) -> None:
        """Start the command sequence of envs ``ids`` afresh."""
        self.steps[ids] = 0
        self.commands[ids] = self._protocol(self.steps[ids]) if self.cfg.mode == "protocol" else self._draw(len(ids))

    def step(self) -> None:
        """Advance one policy step; resample or follow the schedule."""
        self.steps += 1
        if self.cfg.mode == "protocol":
            self.commands[:] = self._protocol(self.steps)
            return
        period = max(1, round(self.cfg.resample_s / self.dt))
        due = np.where(self.steps % period == 0)[0]
        if len(due):
            self.commands[due] = self._draw(len(due))
