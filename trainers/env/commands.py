"""Velocity commands (vx, vy, wz) in the base frame: legged_gym-style random draws, or the paper's protocol."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from trainers.env.config import CommandConfig
from trainers.errors import UserInputError


class CommandGenerator:
    """Per-env commands (N, 3) on ``device``, resampled on a timer (``ranges``) or following a schedule
    (``protocol``). Random draws come from the env's numpy generator (the same stream on every device)."""

    def __init__(self, cfg: CommandConfig, num_envs: int, dt: float, rng: np.random.Generator,
                 device: str | torch.device = "cpu"):
        self.cfg, self.dt, self.rng, self.device = cfg, dt, rng, device
        self.commands = torch.zeros((num_envs, 3), dtype=torch.float64, device=device)
        self.scale = 1.0  # command curriculum: the ranges' share used by later draws (trainers/env/curriculum.py)
        self.steps = torch.zeros(num_envs, dtype=torch.int64, device=device)  # policy steps since the episode start
        # envs on the protocol's schedule: all in protocol mode, the first round(protocol_share x N) in ranges mode
        on = num_envs if cfg.mode == "protocol" else int(round(cfg.protocol_share * num_envs))
        self.on_protocol = torch.arange(num_envs, device=device) < on
        self._any_ranges = on < num_envs
        if on:
            durations = np.array([seg[0] for seg in cfg.protocol])
            if (durations <= 0).any():
                raise UserInputError("commands.protocol durations must be > 0")
            # segment ends in whole policy steps, so 5 s at 50 Hz is exactly step 250
            ends = np.round(np.cumsum(durations) / dt).astype(np.int64)
            self._ends = torch.as_tensor(ends, device=device)
            self._values = torch.as_tensor(np.array([seg[1:] for seg in cfg.protocol], dtype=float), device=device)

    def _draw(self, n: int) -> Tensor:
        c, s = self.cfg, self.scale
        draw = np.stack([self.rng.uniform(*c.lin_vel_x, n), self.rng.uniform(*c.lin_vel_y, n),
                         self.rng.uniform(*c.ang_vel_yaw, n)], axis=1)
        cmd = torch.as_tensor(draw, device=self.device) * s
        small = torch.linalg.vector_norm(cmd[:, :2], dim=1) < c.small_to_zero
        cmd[small, :2] = 0.0
        if c.standing_fraction > 0:
            cmd[torch.as_tensor(self.rng.uniform(size=n) < c.standing_fraction, device=self.device)] = 0.0
        return cmd

    def _protocol(self, steps: Tensor) -> Tensor:
        phase = steps % self._ends[-1]
        return self._values[torch.searchsorted(self._ends, phase, right=True)]

    def _follow_protocol(self, ids: Tensor) -> None:
        """Envs ``ids`` that are on the protocol take its command at their step (the others keep theirs)."""
        ids = ids[self.on_protocol[ids]]
        if len(ids):
            self.commands[ids] = self._protocol(self.steps[ids])

    def reset(self, ids: Tensor) -> None:
        """Start the command sequence of envs ``ids`` afresh."""
        self.steps[ids] = 0
        if self._any_ranges:  # every id draws (an env on the protocol too), so the others' draws do not depend on the share
            self.commands[ids] = self._draw(len(ids))
        self._follow_protocol(ids)

    def step(self) -> None:
        """Advance one policy step; resample or follow the schedule."""
        self.steps += 1
        if self._any_ranges:
            period = max(1, round(self.cfg.resample_s / self.dt))
            due = torch.nonzero(self.steps % period == 0).squeeze(1)
            if len(due):
                self.commands[due] = self._draw(len(due))
        self._follow_protocol(torch.arange(len(self.steps), device=self.steps.device))
