"""The 16 reward terms of the paper's reward table, as plain functions of the batched step state.

Each term returns shape (num_envs,). The total reward is  r = sum_i w_i * dt * r_i  with the paper's
weights w_i and dt the policy period (0.02 s). Every term is declared once, in ``TERMS`` at the end of this
file: its name, function, weight, row label and the ``RewardConfig`` fields its function reads; the names
(``trainers.names``), the weight tables and ``compute_terms`` derive from it. The dynamics reward
(``trainers.names.DYNAMICS_TERM``) is added by the algorithm, which owns the ID head's prediction.

Torque tau is the torque applied over the policy step: the mean of the actuator's output over the
``decimation`` substeps (the same tau_a the ID head learns to predict).

Every term is torch on the env's device (one copy of the math for either physics backend, issue 14); the
env keeps its state in float64 tensors, so the terms are float64.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Literal, get_args

import torch
from torch import Tensor

from trainers.errors import UserInputError


@dataclass
class StepState:
    """Everything the reward terms read, for one policy step. Shapes: N envs, 12 joints, 4 feet."""

    lin_vel_b: Tensor  # (N, 3) base linear velocity, base frame [m/s]
    ang_vel_b: Tensor  # (N, 3) base angular velocity, base frame [rad/s]
    projected_gravity: Tensor  # (N, 3) unit gravity in the base frame
    base_height: Tensor  # (N,) base z above the mean terrain height under the feet [m]
    commands: Tensor  # (N, 3) vx, vy [m/s], wz [rad/s]
    q: Tensor  # (N, 12) rad
    dq: Tensor  # (N, 12) rad/s
    dq_prev: Tensor  # (N, 12) rad/s, one policy step earlier
    tau: Tensor  # (N, 12) N m, mean applied torque over the policy step
    actions: Tensor  # (N, 12) a_t
    actions_prev: Tensor  # (N, 12) a_{t-1}
    q_des: Tensor  # (N, 12) position targets q^d_t
    q_des_prev: Tensor  # (N, 12) q^d_{t-1}
    q_des_prev2: Tensor  # (N, 12) q^d_{t-2}
    foot_contact: Tensor  # (N, 4) bool
    foot_vel: Tensor  # (N, 4, 3) world frame [m/s]
    collision_contacts: Tensor  # (N, B) contact force magnitude on penalized bodies [N]
    soft_q_lower: Tensor  # (12,) rad
    soft_q_upper: Tensor  # (12,) rad
    dt: float  # policy period [s]
    foot_air_time: Tensor | None = None  # (N, 4) time since each foot last touched, counted to this step [s]
    foot_first_contact: Tensor | None = None  # (N, 4) bool: the foot touches down at this step
    foot_angvel: Tensor | None = None  # (N, 4, 3) angular velocity of each foot (its calf), world frame [rad/s]
    foot_radius: Tensor | None = None  # (4,) foot sphere radius [m]
    foot_clearance: Tensor | None = None  # (N, 4) foot sphere bottom above the terrain under it [m]


def tracking_lin_vel(s: StepState, sigma: float) -> Tensor:
    """Projected forward speed: 1 at or above the commanded speed, exp(-(v_pr - |v_cmd|)^2 / sigma) below.

    v_pr = v_xy . v_cmd / |v_cmd|. For a zero command (|v_cmd| < 1e-3) the target is standing still:
    exp(-|v_xy|^2 / sigma).
    """
    cmd = s.commands[:, :2]
    speed = torch.linalg.vector_norm(cmd, dim=1)
    v_xy = s.lin_vel_b[:, :2]
    moving = speed > 1e-3
    direction = cmd / torch.where(moving, speed, 1.0)[:, None]
    v_pr = (v_xy * direction).sum(1)
    r_moving = torch.where(v_pr >= speed, 1.0, torch.exp(-((v_pr - speed) ** 2) / sigma))
    r_still = torch.exp(-(v_xy ** 2).sum(1) / sigma)
    return torch.where(moving, r_moving, r_still)


def tracking_lin_vel_two_sided(s: StepState, sigma: float, sigma_y: float | None = None) -> Tensor:
    """exp(-e_x^2 / sigma - e_y^2 / sigma_y), e = v_cmd - v_xy in the base frame; sigma_y = sigma (None) is
    legged_gym's exp(-||e||^2 / sigma): penalises overspeed and lateral drift and sway as well."""
    err = s.commands[:, :2] - s.lin_vel_b[:, :2]
    if sigma_y is None:  # legged_gym's form, computed as before v15 so that earlier runs repeat to the bit
        return torch.exp(-(err ** 2).sum(1) / sigma)
    return torch.exp(-err[:, 0] ** 2 / sigma - err[:, 1] ** 2 / sigma_y)


LinVelForm = Literal["saturating", "two_sided"]  # RewardConfig.lin_vel_form
LIN_VEL_FORMS: tuple = get_args(LinVelForm)


def tracking_lin_vel_of_form(s: StepState, form: str, sigma: float, sigma_y: float | None) -> Tensor:
    """The linear-velocity term of ``form`` (``LIN_VEL_FORMS``): ``tracking_lin_vel`` (saturating, the
    paper's) or ``tracking_lin_vel_two_sided`` (with ``sigma_y``: None is sigma)."""
    if form == "two_sided":
        return tracking_lin_vel_two_sided(s, sigma, sigma_y)
    return tracking_lin_vel(s, sigma)


def tracking_ang_vel(s: StepState, sigma: float) -> Tensor:
    """exp(-(w_cmd - w_z)^2 / sigma)."""
    return torch.exp(-((s.commands[:, 2] - s.ang_vel_b[:, 2]) ** 2) / sigma)


def orientation_l2(s: StepState) -> Tensor:
    """||g_xy||^2 of the projected gravity."""
    return (s.projected_gravity[:, :2] ** 2).sum(1)


def lin_vel_z_l2(s: StepState) -> Tensor:
    """v_z^2."""
    return s.lin_vel_b[:, 2] ** 2


def ang_vel_xy_l2(s: StepState) -> Tensor:
    """||w_xy||^2."""
    return (s.ang_vel_b[:, :2] ** 2).sum(1)


def base_height_l2(s: StepState, target: float) -> Tensor:
    """(h - h_target)^2."""
    return (s.base_height - target) ** 2


def collision_count(s: StepState, threshold: float) -> Tensor:
    """Number of penalized bodies (thighs, calves without feet) with contact force > threshold."""
    return (s.collision_contacts > threshold).sum(1).to(s.tau.dtype)


def feet_slip_l2(s: StepState) -> Tensor:
    """sum over feet of c_i ||v_f,i||^2 (c_i: foot i in contact)."""
    return (s.foot_contact * (s.foot_vel ** 2).sum(2)).sum(1)


def torques_l2(s: StepState) -> Tensor:
    """||tau||^2."""
    return (s.tau ** 2).sum(1)


def dof_pos_limits_l1(s: StepState) -> Tensor:
    """sum over joints of the distance outside the soft joint range [rad]."""
    below = (s.soft_q_lower - s.q).clamp(min=0.0)
    above = (s.q - s.soft_q_upper).clamp(min=0.0)
    return (below + above).sum(1)


def dof_vel_l2(s: StepState) -> Tensor:
    """||dq||^2."""
    return (s.dq ** 2).sum(1)


def dof_acc_l2(s: StepState) -> Tensor:
    """||(dq_{t-1} - dq_t) / dt||^2."""
    return (((s.dq_prev - s.dq) / s.dt) ** 2).sum(1)


def power_l1(s: StepState) -> Tensor:
    """sum over joints of |tau_i dq_i| [W]."""
    return (s.tau * s.dq).abs().sum(1)


def action_rate_l2(s: StepState) -> Tensor:
    """||a_{t-1} - a_t||^2."""
    return ((s.actions_prev - s.actions) ** 2).sum(1)


def smoothness_1_l2(s: StepState) -> Tensor:
    """||q^d_t - q^d_{t-1}||^2."""
    return ((s.q_des - s.q_des_prev) ** 2).sum(1)


def smoothness_2_l2(s: StepState) -> Tensor:
    """||q^d_t - 2 q^d_{t-1} + q^d_{t-2}||^2."""
    return ((s.q_des - 2 * s.q_des_prev + s.q_des_prev2) ** 2).sum(1)


def air_time_step(air_time: Tensor, contact: Tensor, contact_prev: Tensor,
                  dt: float) -> tuple[Tensor, Tensor, Tensor]:
    """One policy step of legged_gym's foot air-time bookkeeping, all (N, 4).

    A foot counts as touching when in contact now or at the last step (the contact flickers); it touches
    down (``first``) when it touches after time in the air. Returns (air time counted to this step, the
    touchdown mask, the air time carried to the next step: 0 for touching feet)."""
    touching = contact | contact_prev
    first = (air_time > 0) & touching
    counted = air_time + dt
    return counted, first, counted * ~touching


def feet_air_time(s: StepState, target: float) -> Tensor:
    """sum over feet of (t_air - target) at touchdown, when ||v_cmd,xy|| > 0.1 (legged_gym's stepping term)."""
    if s.foot_air_time is None:
        return torch.zeros_like(s.commands[:, 0])
    moving = torch.linalg.vector_norm(s.commands[:, :2], dim=1) > 0.1
    return ((s.foot_air_time - target) * s.foot_first_contact).sum(1) * moving


def contact_point_slip(v: Tensor, w: Tensor, radius: Tensor) -> Tensor:
    """Horizontal speed (...) of a sphere's lowest point from its centre velocity v (..., 3), angular
    velocity w (..., 3) and radius (...): |(v + w x (-r z))_xy| = |(v_x - r w_y, v_y + r w_x)|."""
    return torch.hypot(v[..., 0] - radius * w[..., 1], v[..., 1] + radius * w[..., 0])


def feet_contact_slip(s: StepState) -> Tensor:
    """sum over feet in contact of the contact point's horizontal speed squared, ||v_p,xy||^2 (what
    `lab walk-check` reports as slip; the paper's feet_slip term reads the foot centre's 3-D speed)."""
    if s.foot_angvel is None:
        return torch.zeros_like(s.commands[:, 0])
    slip = contact_point_slip(s.foot_vel, s.foot_angvel, s.foot_radius)
    return (s.foot_contact * slip ** 2).sum(1)


def feet_clearance_speed(s: StepState, target: float) -> Tensor:
    """sum over feet of |h* - h| ||v_xy||: a foot moving sideways pays for every metre it is off the
    swing height h* (feet must lift before they travel and stop before they land; Playground's clearance)."""
    if s.foot_clearance is None:
        return torch.zeros_like(s.commands[:, 0])
    speed = torch.linalg.vector_norm(s.foot_vel[..., :2], dim=2)  # (N, 4) foot centre's horizontal speed
    return ((target - s.foot_clearance).abs() * speed).sum(1)


@dataclass(frozen=True)
class RewardTerm:
    """One reward term: its share of the reward is  w * dt * func(s, **{kw: cfg.<field>})."""

    name: str
    func: Callable[..., Tensor]  # (StepState, **params) -> (N,) the raw term r_i
    weight: float  # w_i before x dt: the paper's table ("Active Reward Function Components"); shaping: 0 (off)
    label: str  # its row in the reward table (the paper's "Reward Improvements" names)
    params: Mapping[str, str] = field(default_factory=dict)  # func keyword -> RewardConfig field
    paper: bool = True  # False: shaping outside the paper's table, off unless a weight is set


def _shaping(name: str, func: Callable[..., Tensor], label: str, **params: str) -> RewardTerm:
    return RewardTerm(name, func, 0.0, f"{label} (shaping, not in the paper)", params, paper=False)


# The paper's 16 terms in the order of its reward table, then the shaping terms (reported as their own rows).
TERMS: tuple[RewardTerm, ...] = (
    RewardTerm("tracking_lin_vel", tracking_lin_vel_of_form, 1.0, "Tracking Linear Vel",
               {"form": "lin_vel_form", "sigma": "tracking_sigma", "sigma_y": "tracking_lateral_sigma"}),
    RewardTerm("tracking_ang_vel", tracking_ang_vel, 0.5, "Tracking Angular Vel", {"sigma": "tracking_ang_sigma"}),
    RewardTerm("orientation", orientation_l2, -5.0, "Orientation"),
    RewardTerm("lin_vel_z", lin_vel_z_l2, -0.02, "Linear Velocity Z"),
    RewardTerm("ang_vel_xy", ang_vel_xy_l2, -0.001, "Angular Velocity XY"),
    RewardTerm("base_height", base_height_l2, -30.0, "Base Height", {"target": "base_height_target"}),
    RewardTerm("collision", collision_count, -5.0, "Collision", {"threshold": "contact_force_threshold"}),
    RewardTerm("feet_slip", feet_slip_l2, -0.04, "Feet Slip"),
    RewardTerm("torques", torques_l2, -1e-4, "Torques"),
    RewardTerm("dof_pos_limits", dof_pos_limits_l1, -10.0, "DOF Pos Limits"),
    RewardTerm("dof_vel", dof_vel_l2, -1e-4, "DOF Velocity"),
    RewardTerm("dof_acc", dof_acc_l2, -2.5e-7, "DOF Acceleration"),
    RewardTerm("power", power_l1, -2e-5, "Power Consumption"),
    RewardTerm("action_rate", action_rate_l2, -0.01, "Action Rate"),
    RewardTerm("smoothness_1", smoothness_1_l2, -0.1, "Action Smoothness 1"),
    RewardTerm("smoothness_2", smoothness_2_l2, -0.1, "Action Smoothness 2"),
    _shaping("feet_air_time", feet_air_time, "Feet Air Time", target="air_time_target"),
    _shaping("feet_contact_slip", feet_contact_slip, "Feet Contact-Point Slip"),
    _shaping("feet_clearance_speed", feet_clearance_speed, "Feet Clearance x Speed", target="clearance_target"),
)
TERM_NAMES: tuple[str, ...] = tuple(t.name for t in TERMS)
PAPER_WEIGHTS: dict[str, float] = {t.name: t.weight for t in TERMS if t.paper}
SHAPING_WEIGHTS: dict[str, float] = {t.name: t.weight for t in TERMS if not t.paper}


def compute_terms(s: StepState, cfg, weights: Mapping[str, float] | None = None) -> dict[str, Tensor]:
    """The raw value r_i (N,) of every term, in ``TERMS`` order, with each function's parameters read from
    ``cfg`` (a ``RewardConfig``); with ``weights``, terms of weight 0 are skipped (absent from the dict)."""
    return {t.name: t.func(s, **{kw: getattr(cfg, f) for kw, f in t.params.items()}) for t in TERMS
            if weights is None or weights[t.name] != 0}


def resolve_weights(overrides: dict[str, float]) -> dict[str, float]:
    """Every term's weight (``TERMS``) with ``overrides`` applied; unknown names raise UserInputError."""
    unknown = sorted(set(overrides) - set(TERM_NAMES))
    if unknown:
        raise UserInputError(f"unknown reward term(s) {', '.join(unknown)}; known: {', '.join(TERM_NAMES)}")
    return {**PAPER_WEIGHTS, **SHAPING_WEIGHTS, **overrides}
