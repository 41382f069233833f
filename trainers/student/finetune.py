"""PPO fine-tuning of a DAgger student on its own return, its teacher's labels kept as a regularizer.

Why: imitating a privileged teacher, the student learns E[a_t | h_t]. Where the teacher's action rests on what a
history cannot tell yet (a robot's COM displacement in its first second after a spawn), that mean need not keep
the robot up: the imitation gap. Here the student is also trained on what its own actions earn.

Per iteration, ``steps`` policy steps in the env with a_t ~ N(pi_s(h_t), sigma^2) (sigma: the teacher's
exploration std, fixed), the env's reward r_t (the task's: the student has no ID head, so no r_dyn), values V(s_t)
from the teacher's privileged critic (fine-tuned too), a time-out bootstrapped as r_t + gamma V(s_t) (rsl-rl's
reading), and GAE advantages

    delta_t = r_t + gamma (1 - d_t) V(s_{t+1}) - V(s_t),   A_t = delta_t + gamma lambda (1 - d_t) A_{t+1},

returns R_t = A_t + V(s_t). Then ``epochs`` x ``minibatches`` Adam steps over the iteration's samples on

    L = -min(rho_t A'_t, clip(rho_t, 1 - eps, 1 + eps) A'_t) + c_v (V(s_t) - R_t)^2 + c_bc L_dagger,

rho_t = pi(a_t | h_t) / pi_old(a_t | h_t), A' the advantages normalised over the minibatch, L_dagger the DAgger
loss (``distillation_loss``) on the teacher's labels of the same states. gamma, lambda, eps and c_v are the
teacher's PPO settings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from trainers.student.dagger import History, Student, distillation_loss


@dataclass(frozen=True)
class PPOSettings:
    """The teacher's PPO constants the fine-tuning reuses (its run config's ``ppo`` section)."""

    gamma: float
    lam: float
    clip: float
    value_coef: float


def gaussian_log_prob(actions: torch.Tensor, mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """log N(a; mu, diag(sigma^2)) summed over the action dims: (B, A), (B, A), (A,) -> (B,)."""
    z = (actions - mean) / std
    return (-0.5 * z ** 2 - torch.log(std) - 0.5 * math.log(2 * math.pi)).sum(-1)


def gae(rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor, last_values: torch.Tensor,
        gamma: float, lam: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and returns (module doc) of a rollout: rewards, values, dones (T, N), last_values (N,) the
    critic's values after the last step; (A, R), each (T, N)."""
    adv = torch.zeros_like(rewards)
    running = torch.zeros_like(last_values)
    for t in reversed(range(len(rewards))):
        next_values = last_values if t == len(rewards) - 1 else values[t + 1]
        alive = 1.0 - dones[t].float()
        delta = rewards[t] + gamma * alive * next_values - values[t]
        running = delta + gamma * lam * alive * running
        adv[t] = running
    return adv, adv + values


def clipped_surrogate(log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantages: torch.Tensor,
                      clip: float) -> torch.Tensor:
    """-mean(min(rho A, clip(rho, 1 - eps, 1 + eps) A)), rho = exp(log_prob - old_log_prob); all (B,)."""
    rho = torch.exp(log_prob - old_log_prob)
    return -torch.min(rho * advantages, torch.clamp(rho, 1 - clip, 1 + clip) * advantages).mean()


def teacher_std(student: Student) -> torch.Tensor:
    """The teacher's exploration std per action dim, (A,): its Gaussian's std for any mean (state-independent)."""
    dist = student.teacher.distribution
    dist.update(torch.zeros(1, student.teacher.num_action_params))
    return dist.std.detach().reshape(-1).clone()


def ppo_iteration(student: Student, critic, env, hist: History, obs, opt: torch.optim.Optimizer, steps: int,
                  epochs: int, minibatches: int, ppo: PPOSettings, bc_weight: float, latent_weight: float,
                  std: torch.Tensor) -> tuple[object, dict[str, float]]:
    """One rollout and update (module doc); returns the latest observations and the mean metrics."""
    H, O, L, A, ACT, LOGP, V, R, D, CRIT = [], [], [], [], [], [], [], [], [], []
    with torch.no_grad():
        for _ in range(steps):
            h = hist.push(obs["policy"]).clone()
            l_t = student.teacher_latent(obs["privileged"])
            a_t = student.teacher_action(obs["policy"], l_t)
            mean = student(h)
            action = mean + std * torch.randn_like(mean)
            value = critic(obs).reshape(-1)
            H.append(h), O.append(obs["policy"]), L.append(l_t), A.append(a_t), CRIT.append(obs)
            ACT.append(action), LOGP.append(gaussian_log_prob(action, mean, std)), V.append(value)
            obs, reward, dones, extras = env.step(action)
            time_outs = extras.get("time_outs")
            if time_outs is not None:
                reward = reward + ppo.gamma * value * time_outs.float()
            R.append(reward), D.append(dones)
            done_ids = torch.nonzero(dones).flatten()
            if len(done_ids):
                hist.reset(done_ids, obs["policy"])
        adv, ret = gae(torch.stack(R), torch.stack(V), torch.stack(D), critic(obs).reshape(-1), ppo.gamma, ppo.lam)
    h_all, o_all, l_all, a_all = (torch.cat(x) for x in (H, O, L, A))
    act_all, logp_all, adv_all, ret_all = torch.cat(ACT), torch.cat(LOGP), adv.reshape(-1), ret.reshape(-1)
    crit_all = torch.cat(CRIT)
    sums = {"rl_surrogate": 0.0, "rl_value_loss": 0.0, "action_mse": 0.0, "latent_mse": 0.0}
    updates = 0
    for _ in range(epochs):
        for idx in torch.randperm(len(h_all)).chunk(minibatches):
            l_hat = student.encode(h_all[idx])
            mean = student.policy(o_all[idx], l_hat)
            a = adv_all[idx]
            a = (a - a.mean()) / (a.std() + 1e-8)
            surrogate = clipped_surrogate(gaussian_log_prob(act_all[idx], mean, std), logp_all[idx], a, ppo.clip)
            value_loss = ((critic(crit_all[idx]).reshape(-1) - ret_all[idx]) ** 2).mean()
            bc, m = distillation_loss(a_all[idx], mean, l_all[idx], l_hat, latent_weight)
            loss = surrogate + ppo.value_coef * value_loss + bc_weight * bc
            opt.zero_grad()
            loss.backward()
            opt.step()
            for k, v in (("rl_surrogate", float(surrogate.detach())), ("rl_value_loss", float(value_loss.detach())),
                         ("action_mse", m["action_mse"]), ("latent_mse", m["latent_mse"])):
                sums[k] += v
            updates += 1
    return obs, {**{k: v / updates for k, v in sums.items()}, "beta": 0.0,
                 "rl_reward": float(torch.stack(R).mean())}
