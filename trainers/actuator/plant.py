"""The reference actuator plant: a documented stand-in for the GO2's motors, used to make actuator logs.

No real GO2 actuator data is available to this project, so the actuator network is fitted to logs of
this plant (``lab actuator generate``). Per joint, at every physics substep (dt = 5 ms):

1. latency: the drive acts on the position error e and velocity dq of the previous substep;
2. PD law with the gains of Unitree's own GO2 training config:  tau_cmd = kp * e - kd * dq
   (kp = 20 N m/rad, kd = 0.5 N m s/rad);
3. torque-speed saturation: |tau| <= tau_max while the motor brakes; while it drives (tau and dq of
   one sign) the available torque falls linearly from tau_max at ``knee`` * v_max to 0 at v_max
   (tau_max, v_max from the motor limits in ``constants``);
4. first-order torque lag with time constant ``lag`` (5 ms): tau_l += (1 - exp(-dt/lag)) (tau_cmd - tau_l);
5. friction in the drive: tau = tau_l - (f_c tanh(dq / 0.05) + b_v dq), f_c = 0.15 N m, b_v = 0.02 N m s/rad;
6. torque ripple: Gaussian noise of ``noise`` N m (std).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trainers.robot import constants as C


@dataclass(frozen=True)
class PlantParams:
    kp: float = C.PD_STIFFNESS
    kd: float = C.PD_DAMPING
    dt: float = 0.005
    lag: float = 0.005  # s
    knee: float = 0.6  # share of v_max where the torque-speed curve starts to fall
    coulomb: float = 0.15  # N m
    viscous: float = 0.02  # N m s / rad
    noise: float = 0.1  # N m


class ReferencePlant:
    """Batched plant over (num_envs, 12) joints; call ``torque`` once per physics substep."""

    def __init__(self, num_envs: int, torque_limit: np.ndarray, velocity_limit: np.ndarray,
                 params: PlantParams = PlantParams(), seed: int = 0):
        self.p = params
        self.tau_max = np.broadcast_to(torque_limit, (num_envs, 12)).copy()
        self.v_max = np.broadcast_to(velocity_limit, (num_envs, 12)).copy()
        self.alpha = 1.0 - np.exp(-params.dt / params.lag)
        self.e_prev = np.zeros((num_envs, 12))
        self.dq_prev = np.zeros((num_envs, 12))
        self.tau_lag = np.zeros((num_envs, 12))
        self.rng = np.random.default_rng(seed)

    def reset(self, ids: np.ndarray, e: np.ndarray, dq: np.ndarray) -> None:
        """Start envs ``ids`` from error e and velocity dq (len(ids), 12) with the lag at rest."""
        self.e_prev[ids] = e
        self.dq_prev[ids] = dq
        self.tau_lag[ids] = self.p.kp * e - self.p.kd * dq

    def torque(self, e: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Output torque (num_envs, 12) [N m] for position error e = q_des - q and velocity dq."""
        p = self.p
        tau_cmd = p.kp * self.e_prev - p.kd * self.dq_prev  # latency: last substep's inputs
        self.e_prev[...] = e
        self.dq_prev[...] = dq
        driving = np.sign(tau_cmd) == np.sign(dq)
        speed_share = np.clip((self.v_max - np.abs(dq)) / ((1 - p.knee) * self.v_max), 0.0, 1.0)
        available = np.where(driving, self.tau_max * speed_share, self.tau_max)
        tau_cmd = np.clip(tau_cmd, -available, available)
        self.tau_lag += self.alpha * (tau_cmd - self.tau_lag)
        friction = p.coulomb * np.tanh(dq / 0.05) + p.viscous * dq
        noise = self.rng.normal(0.0, p.noise, size=dq.shape) if p.noise > 0 else 0.0
        return self.tau_lag - friction + noise
