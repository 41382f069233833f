"""The paper's nine real-robot metrics of one robot log (N steps, 12 joints, period dt).

- Position Error RMS [rad]    = sqrt(mean_{t,j} (q_des - q)^2)
- Torque Mean [N m]           = mean_{t,j} |tau|
- Torque Rate RMS [N m/s]     = sqrt(mean_{t>=1,j} ((tau_t - tau_{t-1}) / dt)^2)
- Action Rate RMS [rad/s]     = sqrt(mean_{t>=1,j} ((q_des_t - q_des_{t-1}) / dt)^2)
- Action Acc. RMS [rad/s^2]   = sqrt(mean_{t>=2,j} ((q_des_t - 2 q_des_{t-1} + q_des_{t-2}) / dt^2)^2)
- DoF Vel. RMS [rad/s]        = sqrt(mean_{t,j} dq^2)
- Mechanical Power [W]        = mean_t sum_j |tau dq|
- Energy Consumption [J]      = sum_{t,j} |tau dq| dt
- Safe Occupancy Zone [%]     = 100 * share of steps t >= 1 where every joint has |tau| <= frac * limit_j
                                and |tau_t - tau_{t-1}| / dt <= rate_max
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reports.robot_log import RobotLog
from trainers.robot import constants as C

DEFAULT_TORQUE_SAFE_FRAC = 0.8
DEFAULT_TORQUE_RATE_SAFE = 300.0  # N m / s
TORQUE_LIMITS = np.array([C.TORQUE_LIMIT[j] for j in C.JOINT_NAMES])


@dataclass(frozen=True)
class Metric:
    key: str
    label: str
    unit: str
    higher_is_better: bool


METRICS: tuple[Metric, ...] = (
    Metric("position_error_rms", "Position Error RMS", "rad", False),
    Metric("torque_mean", "Torque Mean", "N·m", False),
    Metric("torque_rate_rms", "Torque Rate RMS", "N·m/s", False),
    Metric("action_rate_rms", "Action Rate RMS", "rad/s", False),
    Metric("action_acc_rms", "Action Acc. RMS", "rad/s^2", False),
    Metric("dof_vel_rms", "DoF Vel. RMS", "rad/s", False),
    Metric("mechanical_power", "Mechanical Power", "W", False),
    Metric("energy", "Energy Consumption", "J", False),
    Metric("safe_occupancy", "Safe Occupancy Zone", "%", True),
)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x ** 2)))


def compute(q: np.ndarray, dq: np.ndarray, q_des: np.ndarray, tau: np.ndarray, dt: float,
            torque_safe_frac: float = DEFAULT_TORQUE_SAFE_FRAC, torque_rate_safe: float = DEFAULT_TORQUE_RATE_SAFE,
            torque_limits: np.ndarray = TORQUE_LIMITS) -> dict[str, float]:
    """The nine metrics from (N, 12) arrays at period dt [s]."""
    tau_rate = np.diff(tau, axis=0) / dt
    power = np.abs(tau * dq)
    safe = (np.abs(tau[1:]) <= torque_safe_frac * torque_limits).all(1) & (np.abs(tau_rate) <= torque_rate_safe).all(1)
    return {
        "position_error_rms": _rms(q_des - q),
        "torque_mean": float(np.mean(np.abs(tau))),
        "torque_rate_rms": _rms(tau_rate),
        "action_rate_rms": _rms(np.diff(q_des, axis=0) / dt),
        "action_acc_rms": _rms((q_des[2:] - 2 * q_des[1:-1] + q_des[:-2]) / dt ** 2),
        "dof_vel_rms": _rms(dq),
        "mechanical_power": float(np.mean(power.sum(1))),
        "energy": float(power.sum() * dt),
        "safe_occupancy": float(100.0 * safe.mean()),
    }


def log_metrics(log: RobotLog, **kwargs) -> dict[str, float]:
    """The nine metrics of a RobotLog."""
    return compute(log.joints("q"), log.joints("dq"), log.joints("q_des"), log.joints("tau"), log.dt, **kwargs)
