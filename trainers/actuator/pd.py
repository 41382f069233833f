"""Plain PD joint control: tau = kp * (q_des - q) - kd * dq (the paper's future-work comparison)."""

from __future__ import annotations

import numpy as np

from trainers.robot import constants as C


class PDActuator:
    """Batched PD over (num_envs, 12); stateless, so ``reset`` does nothing."""

    def __init__(self, kp: float = C.PD_STIFFNESS, kd: float = C.PD_DAMPING):
        self.kp, self.kd = kp, kd

    def reset(self, ids: np.ndarray, e: np.ndarray, dq: np.ndarray) -> None:
        """No state to reset."""

    def torque(self, e: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """tau = kp e - kd dq, (num_envs, 12) [N m]."""
        return self.kp * e - self.kd * dq
