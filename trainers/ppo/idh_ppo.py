"""PPO with the Intrinsic Dynamics head: dynamics reward at rollout time, dynamics loss in the update.

Changes to rsl-rl's PPO, all here and small:
- ``act``: keeps the ID head's prediction tau_p for the observed state;
- ``process_env_step``: tau_a, the torque the actuator applied during the step (the env's
  ``tau_applied`` observation group of the next observation), becomes (1) the dynamics reward
  r_dyn = w_dyn * dt * ||tau_a - tau_p||^2, added to the env reward before PPO stores it, and (2) the
  training label of the stored transition. ``reward_dt`` (x dt or not) and ``reward_reduce`` (sum or mean
  over the joints) choose how r_dyn is read from the paper (``dynamics.dynamics_reward``). When the env
  clips its total reward at zero (legged_gym's only_positive_rewards), ``reward_inside_clip`` puts r_dyn
  into the total before that clip, like any other term, r = max(0, sum_i w_i dt r_i + r_dyn), or (False)
  adds it after the clip, r = max(0, sum_i w_i dt r_i) + r_dyn. The config's default reading and why
  (read as written, an untrained head's error clipped most steps' reward to zero): docs/training.md,
  "Dynamics reward and loss";
- ``update``: the actor adds L_dyn = alpha_dyn * ||tau_a - tau_p||^2 to PPO's loss through its backward
  pass (``dynamics.AddLossGradient``), so one optimizer trains trunk, heads and critic together. With
  alpha_dyn = 0 the head gets no gradient at all (PPO's loss does not touch its rows).
- ``critic_only`` (set by the student's teacher adaptation while its actor is frozen): ``update`` trains the
  critic alone (``_update_critic``), skipping the actor's forward pass, which adds nothing to a frozen actor's
  gradients; the critic, Adam's state and the RNG end as rsl-rl's full update leaves them.
- ``begin_iteration``: the exploration-noise cap (``noise_cap.noise_std_cap``) for the coming iteration,
  logged as ``curriculum/noise_std_cap`` while one is configured.
The dynamics reward is logged as its own reward term, ``episode_sum/dynamics``, beside the 16 others.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from trainers.names import (
    CLIPPED_FRACTION,
    DYNAMICS_REWARD_SHARE,
    DYNAMICS_TERM,
    PENALTY_SCALE,
    ENV_TERMS,
    NOISE_STD_CAP,
    TORQUE_ERROR_ROLLOUT,
    UNCLIPPED_REWARD,
    episode_sum_key,
)
from trainers.ppo.dynamics import check_coefficients, dynamics_reward
from trainers.ppo.idh_actor import TORQUE_LABEL_GROUP
from trainers.ppo.noise_cap import check_noise_std_cap, noise_std_cap, set_std_upper
from trainers.rsl_adapter import PPO, TensorDict


class TrainingDivergedError(RuntimeError):
    """A non-finite action or loss: training cannot go on from this state."""


class IDHPPO(PPO):
    def __init__(self, actor, critic, storage, *, alpha_dyn: float, w_dyn: float, dt: float, update_threads: int,
                 reward_inside_clip: bool, reward_dt: bool, reward_reduce: str,
                 noise_std_cap: tuple[float, float], noise_std_cap_iterations: tuple[int, int], **ppo_kwargs) -> None:
        """Every ID-head setting is required: the run's config (``lab/config/schema.py``, ``IDHConfig`` and
        ``PPOConfig``) is their one source, passed through ``lab/config/rsl.py``."""
        check_coefficients(alpha_dyn, w_dyn)
        problem = check_noise_std_cap(tuple(noise_std_cap), tuple(noise_std_cap_iterations))
        if problem:
            raise ValueError(problem)
        super().__init__(actor, critic, storage, **ppo_kwargs)
        self.w_dyn = w_dyn
        self.reward_dt, self.reward_reduce = dt if reward_dt else 1.0, reward_reduce
        self.update_threads = update_threads  # torch threads during update(); collection keeps its own
        self.reward_inside_clip = reward_inside_clip
        self.has_head = getattr(self._raw_actor, "num_torques", 0) > 0
        if not self.has_head and (alpha_dyn > 0 or w_dyn < 0):
            raise ValueError("alpha_dyn/w_dyn need an ID head (policy with num_torques = 12)")
        self._raw_actor.dynamics_loss_coef = alpha_dyn
        self._tau_pred: torch.Tensor | None = None
        self._dyn_episode = torch.zeros(storage.num_envs, device=self.device)
        self._noise_schedule = (tuple(noise_std_cap), tuple(noise_std_cap_iterations))
        self.std_cap: float | None = None  # the cap in force; None: rsl-rl's own bound
        self.critic_only = False  # update() trains the critic alone (a frozen actor, a fixed learning rate)

    def begin_iteration(self, iteration: int) -> None:
        """Set the action std's cap for ``iteration``; before the cap's window (or with none configured) the
        distribution keeps rsl-rl's bound (iterations only move forward, so no cap is ever lifted)."""
        self.std_cap = noise_std_cap(*self._noise_schedule, iteration)
        if self.std_cap is not None:
            set_std_upper(self._raw_actor.distribution, self.std_cap)

    def _params_finite(self) -> bool:
        return all(torch.isfinite(p).all() for m in (self._raw_actor, self._raw_critic) for p in m.parameters())

    def _raise_if_diverged(self, exc: BaseException) -> None:
        """TrainingDivergedError (from ``exc``) when the networks or the action std are no longer usable."""
        if not self._params_finite():
            raise TrainingDivergedError("the policy produced non-finite actions (NaN/inf network parameters); "
                                        "training diverged") from exc
        std = getattr(self._raw_actor, "output_std", None)
        if std is not None and not bool((torch.isfinite(std) & (std > 0)).all()):
            raise TrainingDivergedError("the action std left (0, inf) (an update overshot); training diverged") from exc

    def act(self, obs: TensorDict) -> torch.Tensor:
        try:
            actions = super().act(obs)
        except (RuntimeError, ValueError) as exc:  # torch's Normal refuses NaN/inf parameters before we see actions
            self._raise_if_diverged(exc)
            raise
        if not torch.isfinite(actions).all():
            raise TrainingDivergedError("the policy produced non-finite actions (NaN/inf); training diverged")
        if self.has_head:
            self._tau_pred = self._raw_actor.torque_prediction.detach()
        return actions

    def process_env_step(self, obs: TensorDict, rewards: torch.Tensor, dones: torch.Tensor, extras: dict) -> None:
        if self.std_cap is not None:
            extras.setdefault("log", {})[NOISE_STD_CAP] = self.std_cap
        if self.has_head:
            tau_a = obs[TORQUE_LABEL_GROUP]  # applied during the step just taken
            labelled = self.transition.observations.copy()  # shallow: only the label tensor changes
            labelled[TORQUE_LABEL_GROUP] = tau_a
            self.transition.observations = labelled
            r_dyn = dynamics_reward(tau_a, self._tau_pred, self.w_dyn, self.reward_dt, self.reward_reduce)
            if not torch.isfinite(r_dyn).all():
                raise TrainingDivergedError("the dynamics reward is not finite (the ID head's prediction "
                                            "diverged); training diverged")
            log = extras.setdefault("log", {})
            scaled = r_dyn * log.get(PENALTY_SCALE, 1.0)  # the penalty curriculum's factor; logged at full weight
            if self.reward_inside_clip and UNCLIPPED_REWARD in extras:  # in place: rsl-rl's logger then reports the total reward
                total = extras[UNCLIPPED_REWARD].to(rewards.device) + scaled
                log[CLIPPED_FRACTION] = float((total < 0).float().mean())  # r = max(0, sum_i w_i dt r_i + r_dyn)
                rewards.copy_(torch.clamp(total, min=0.0))
            else:
                rewards += scaled
            self._dyn_episode += r_dyn
            log[TORQUE_ERROR_ROLLOUT] = ((tau_a - self._tau_pred) ** 2).sum(-1).mean()
            done = dones.bool()
            if done.any():
                dyn = self._dyn_episode[done].clone()
                log[episode_sum_key(DYNAMICS_TERM)] = dyn
                env_sums = [log[episode_sum_key(t)] for t in ENV_TERMS if episode_sum_key(t) in log]
                if env_sums:  # |r_dyn sum| / (sum_i |term_i sum| + |r_dyn sum|), per ended episode
                    magnitude = torch.stack([x.to(dyn.device).abs() for x in env_sums]).sum(0) + dyn.abs()
                    log[DYNAMICS_REWARD_SHARE] = dyn.abs() / magnitude.clamp_min(1e-12)
                self._dyn_episode[done] = 0.0
        super().process_env_step(obs, rewards, dones, extras)

    def update(self) -> dict[str, float]:
        self._raw_actor.dynamics_stats = []
        collect_threads = torch.get_num_threads()
        if self.update_threads:
            torch.set_num_threads(self.update_threads)
        try:
            losses = self._update_critic() if self.critic_only else super().update()
        except (RuntimeError, ValueError) as exc:
            self._raise_if_diverged(exc)
            raise
        finally:
            torch.set_num_threads(collect_threads)
        bad = [k for k, v in losses.items() if v is not None and not math.isfinite(v)]
        if bad:
            raise TrainingDivergedError(f"non-finite {', '.join(bad)} loss in the PPO update; training diverged")
        if not self._params_finite():
            raise TrainingDivergedError("the PPO update left non-finite network parameters; training diverged")
        stats = self._raw_actor.dynamics_stats
        if stats:
            for key in stats[0]:
                losses[key] = sum(s[key] for s in stats) / len(stats)
        return losses

    def _update_critic(self) -> dict[str, float]:
        """rsl-rl's ``PPO.update`` with the actor frozen, the value loss alone: per mini-batch
        L = c_v * max((V - R)^2, (V_clip - R)^2) (or c_v * (V - R)^2 unclipped), V_clip = V_old + clamp(V - V_old,
        +-clip), through the critic, its gradient norm clipped, one Adam step. PPO's full loss adds the surrogate and
        the entropy of an actor whose parameters need no gradient, so its gradients are these; the actor's forward
        pass is skipped, and its one use of the RNG, the action it samples per sample and discards, is drawn the
        same way, so the critic, Adam's state and the generator end bit for bit as the full update leaves them
        (tests/test_student.py). Returns {"value": the mean value loss}; the actor's losses are not computed."""
        if any(p.requires_grad for p in self.actor.parameters()) or self.schedule == "adaptive":
            raise ValueError("critic_only needs a frozen actor (requires_grad False) and a fixed learning rate")
        if self.rnd or self.actor.is_recurrent or self.critic.is_recurrent:
            raise ValueError("critic_only covers feed-forward actor and critic without RND")
        value_loss_sum, updates = 0.0, 0
        for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs):
            if self.symmetry:
                self.symmetry.augment_batch(batch, batch.observations.batch_size[0])
            with torch.amp.autocast(device_type=torch.device(self.device).type, enabled=self.use_mixed_precision,
                                    dtype=torch.bfloat16):
                # Normal.sample's draw: torch.normal(mean, std) fills a fresh (B, actions) tensor from N(0, 1)
                torch.empty(batch.actions.shape, device=batch.actions.device).normal_()
                values = self.critic(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[1])
                if self.use_clipped_value_loss:
                    clipped = batch.values + (values - batch.values).clamp(-self.clip_param, self.clip_param)
                    value_loss = torch.max((values - batch.returns).pow(2), (clipped - batch.returns).pow(2)).mean()
                else:
                    value_loss = (batch.returns - values).pow(2).mean()
                loss = self.value_loss_coef * value_loss
            self.optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
            self.optimizer.step()
            value_loss_sum, updates = value_loss_sum + value_loss.item(), updates + 1
        obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(obs)  # a no-op for the adaptation's frozen normalizers, kept as PPO's
        self.critic.update_normalization(obs)
        self.storage.clear()
        return {"value": value_loss_sum / updates}
