"""The paper's dynamics reward and dynamics loss, as pure functions of torque tensors.

tau_a: torque the actuator model applied over the policy step, (N, 12) [N m];
tau_p: the ID head's prediction for the same state, (N, 12) [N m].
"""

from __future__ import annotations

import torch
from typing import Literal

from trainers.errors import UserInputError


def check_coefficients(alpha_dyn: float, w_dyn: float) -> None:
    """The paper's constraints: alpha_dyn >= 0 (a loss weight), w_dyn <= 0 (a penalty)."""
    if alpha_dyn < 0:
        raise UserInputError(f"idh.alpha_dyn must be >= 0 (a loss coefficient), got {alpha_dyn}")
    if w_dyn > 0:
        raise UserInputError(f"idh.w_dyn must be <= 0 (the dynamics reward is a penalty), got {w_dyn}")


RewardReduction = Literal["sum", "mean"]


def dynamics_reward(tau_a: torch.Tensor, tau_p: torch.Tensor, w_dyn: float, dt: float,
                    reduce: str = "sum") -> torch.Tensor:
    """r_dyn = w_dyn * dt * ||tau_a - tau_p||^2 (``reduce`` "sum" over the 12 joints, the paper's norm) or
    w_dyn * dt * ||tau_a - tau_p||^2 / 12 ("mean"); shape (N,). dt = 1 drops the policy-period factor
    (the paper writes r_dyn without it, every other weight "x dt")."""
    sq = (tau_a - tau_p) ** 2
    return w_dyn * dt * (sq.sum(-1) if reduce == "sum" else sq.mean(-1))


def dynamics_loss(tau_a: torch.Tensor, tau_p: torch.Tensor, alpha_dyn: float) -> tuple[torch.Tensor, dict[str, float]]:
    """L_dyn = alpha_dyn * mean over the batch of ||tau_a - tau_p||^2; returns (loss, metrics)."""
    sq_err = ((tau_a - tau_p) ** 2).sum(-1).mean()
    return alpha_dyn * sq_err, {"dynamics": float(alpha_dyn * sq_err.detach()),
                                "torque_prediction_error": float(sq_err.detach())}


class AddLossGradient(torch.autograd.Function):
    """Identity on x; its backward adds dL/d(tau_p) of L = alpha * mean ||tau_p - tau_a||^2 to tau_p's gradient.

    rsl-rl's PPO.update() builds one loss and calls backward() once, with no hook for an extra term.
    Routing the action output through this function makes that single backward() compute the gradient
    of L_PPO + L_dyn: dL_dyn/d tau_p = 2 alpha (tau_p - tau_a) / N. The shared optimizer step and
    gradient clipping then act on the sum, as if L_dyn were added to the PPO loss.
    """

    @staticmethod
    def forward(ctx, x: torch.Tensor, tau_p: torch.Tensor, tau_a: torch.Tensor, alpha: float) -> torch.Tensor:
        ctx.save_for_backward(tau_p, tau_a)
        ctx.alpha = alpha
        return x.view_as(x)

    @staticmethod
    def backward(ctx, grad_x: torch.Tensor):
        tau_p, tau_a = ctx.saved_tensors
        grad_tau = 2.0 * ctx.alpha * (tau_p - tau_a) / tau_p.shape[0]
        return grad_x, grad_tau, None, None
