"""Online DAgger: the student (TCN history encoder + the teacher's frozen policy) acts, the teacher labels.

Per iteration: ``steps`` policy steps of the student in the env (beta = 0: the student's actions are
executed), storing the observation history h_t, the observation o_t, the teacher's latent
l_t = mu(s_hat_t) and action a_t = pi([o_t, l_t]); then ``epochs`` passes over that data train only the
history encoder on  L = ||a_t - a_hat_t||^2 + ||l_t - l_hat_t||^2  with l_hat_t = eta(h_t) and
a_hat_t = pi([o_t, l_hat_t]) (the policy is frozen, its gradient flows into the encoder).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from trainers.student.tcn import TCNEncoder


def distillation_loss(a_teacher: torch.Tensor, a_student: torch.Tensor, l_teacher: torch.Tensor,
                      l_student: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
    """||a - a_hat||^2 + ||l - l_hat||^2, each a mean over the batch of the squared norm; (loss, metrics)."""
    action = ((a_teacher - a_student) ** 2).sum(-1).mean()
    latent = ((l_teacher - l_student) ** 2).sum(-1).mean()
    return action + latent, {"action_mse": float(action.detach()), "latent_mse": float(latent.detach())}


class History:
    """Ring of the last T policy observations per env, (N, T, n_o) oldest first."""

    def __init__(self, num_envs: int, length: int, num_obs: int):
        self.buf = torch.zeros(num_envs, length, num_obs)

    def reset(self, ids: torch.Tensor, obs: torch.Tensor) -> None:
        """Envs ``ids`` start over: their whole window is their current observation."""
        self.buf[ids] = obs[ids].unsqueeze(1)

    def push(self, obs: torch.Tensor) -> torch.Tensor:
        self.buf = torch.roll(self.buf, -1, dims=1)
        self.buf[:, -1] = obs
        return self.buf


class Student(torch.nn.Module):
    """TCN encoder + the teacher's frozen policy trunk (action rows only)."""

    def __init__(self, teacher_actor, history: int = 100):
        super().__init__()
        self.teacher = teacher_actor
        for p in self.teacher.parameters():
            p.requires_grad_(False)
        self.encoder = TCNEncoder(teacher_actor.obs_dim, teacher_actor._latent_dim, history)

    def policy(self, obs: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        """pi([o_t, l]): the teacher's deterministic action from an observation and a latent."""
        x = torch.cat([self.teacher.obs_normalizer(obs), latent], dim=-1)
        out = self.teacher.mlp(x)[..., :self.teacher.num_action_params]
        return self.teacher.distribution.deterministic_output(out) if self.teacher.distribution is not None else out

    def teacher_latent(self, privileged: torch.Tensor) -> torch.Tensor:
        return self.teacher.encode(privileged)

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        """Student action from the observation history (B, T, n_o); o_t is its last row."""
        return self.policy(history[:, -1], self.encoder(history))


@dataclass
class DaggerConfig:
    iterations: int = 100
    steps: int = 24  # policy steps per iteration
    epochs: int = 2
    minibatches: int = 4
    learning_rate: float = 1e-3
    history: int = 100


def dagger_iteration(student: Student, env, hist: History, obs, opt: torch.optim.Optimizer,
                     cfg: DaggerConfig) -> tuple[object, dict[str, float]]:
    """One collection + training pass; returns the latest observations and the mean metrics."""
    H, O, L, A = [], [], [], []
    with torch.no_grad():
        for _ in range(cfg.steps):
            h = hist.push(obs["policy"]).clone()
            l_t = student.teacher_latent(obs["privileged"])
            a_t = student.policy(obs["policy"], l_t)
            H.append(h), O.append(obs["policy"]), L.append(l_t), A.append(a_t)
            obs, _, dones, _ = env.step(student(h))
            done_ids = torch.nonzero(dones).flatten()
            if len(done_ids):
                hist.reset(done_ids, obs["policy"])
    H, O, L, A = (torch.cat(x) for x in (H, O, L, A))
    n = len(H)
    metrics = {"action_mse": 0.0, "latent_mse": 0.0}
    updates = 0
    for _ in range(cfg.epochs):
        perm = torch.randperm(n)
        for idx in perm.chunk(cfg.minibatches):
            l_hat = student.encoder(H[idx])
            loss, m = distillation_loss(A[idx], student.policy(O[idx], l_hat), L[idx], l_hat)
            opt.zero_grad()
            loss.backward()
            opt.step()
            for k in metrics:
                metrics[k] += m[k]
            updates += 1
    return obs, {k: v / max(updates, 1) for k, v in metrics.items()}
