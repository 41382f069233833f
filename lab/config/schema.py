"""Typed training configuration: env (trainers.env.config), PPO, policy networks, ID head, run.

A ``TrainConfig`` is resolved once (``presets.resolve``: configuration + profile + seed + overrides) and
turned into rsl-rl's dict in one place (``rsl.to_rsl_rl``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Annotated, Literal

from trainers.env.config import EnvConfig
from trainers.fields import AT_LEAST_ONE, FLAG, NON_NEGATIVE, POSITIVE, UNIT, Checked, Range
from trainers.ppo.dynamics import RewardReduction

EVALUATION_SEEDS = (0, 1, 2)  # the walk-check seeds that judge a teacher (lab/evaluation/walk_check.py); selection never uses them
INFO_PROTOCOL_ROBOTS = 64  # robots of walk-check's many-robot protocol, shown beside the one-robot verdict (not part of it)
CheckpointSelection = Literal["last", "validation"]  # RunConfig.select_checkpoint
LRSchedule = Literal["adaptive", "fixed"]  # PPOConfig.schedule (rsl-rl's)
# PolicyConfig.activation: the names rsl-rl's resolve_nn_activation knows
Activation = Literal["elu", "selu", "relu", "crelu", "lrelu", "tanh", "sigmoid", "softplus", "gelu", "swish", "mish", "identity"]



def experiment_name(profile: str) -> str:
    """The MLflow experiment of a profile's runs when ``run.experiment`` is empty: ``idh-<profile>``."""
    return f"idh-{profile}"

@dataclass
class PPOConfig:
    """legged_gym's PPO settings (the paper trains on legged_gym)."""

    num_steps_per_env: Annotated[int, AT_LEAST_ONE] = 24
    num_learning_epochs: Annotated[int, AT_LEAST_ONE] = 5
    num_mini_batches: Annotated[int, AT_LEAST_ONE] = 4
    clip_param: Annotated[float, POSITIVE] = 0.2
    gamma: Annotated[float, UNIT] = 0.99
    lam: Annotated[float, UNIT] = 0.95
    value_loss_coef: Annotated[float, NON_NEGATIVE] = 1.0
    entropy_coef: Annotated[float, NON_NEGATIVE] = 0.01
    learning_rate: Annotated[float, POSITIVE] = 1e-3
    max_grad_norm: Annotated[float, POSITIVE] = 1.0
    schedule: LRSchedule = "adaptive"
    desired_kl: Annotated[float, POSITIVE] = 0.01
    use_clipped_value_loss: Annotated[bool, FLAG] = True
    init_noise_std: Annotated[float, POSITIVE] = 1.0
    # exploration-noise cap (trainers/ppo/noise_cap.py): the action std is clamped to at most c, with c =
    # noise_std_cap[0] at iteration noise_std_cap_iterations[0], linearly to noise_std_cap[1] at [1]; no cap
    # before [0] or with (0, 0)
    noise_std_cap: Annotated[tuple[float, float], Checked("trainers.ppo.noise_cap.check_noise_std_cap")] = (0.0, 0.0)
    noise_std_cap_iterations: Annotated[tuple[int, int], Range(0, pair=True)] = (0, 0)
    # left-right mirror augmentation (rsl-rl's symmetry_cfg, trainers/env/symmetry.py): every mini-batch
    # is doubled with its mirrored observations, actions and torque labels (Mittal et al., ICRA 2024)
    symmetry_augmentation: Annotated[bool, FLAG] = False


@dataclass
class PolicyConfig:
    """The paper's architecture table; latent_dim (n_l) is not given there: 16 by default."""

    actor_hidden: Annotated[tuple[int, ...], AT_LEAST_ONE] = (512, 256, 128)
    critic_hidden: Annotated[tuple[int, ...], AT_LEAST_ONE] = (512, 256, 128)
    encoder_hidden: Annotated[tuple[int, ...], AT_LEAST_ONE] = (256, 128)
    latent_dim: Annotated[int, AT_LEAST_ONE] = 16
    activation: Activation = "elu"
    # empirical mean/std normalization of the actor's policy observations and privileged vector and of the
    # critic's input (rsl-rl's EmpiricalNormalization); exports and students carry the normalizers
    obs_normalization: Annotated[bool, FLAG] = False


@dataclass
class IDHConfig:
    """Intrinsic Dynamics head: ``head`` adds n_tau = 12 output rows; coefficients of loss and reward."""

    head: Annotated[bool, FLAG] = True
    alpha_dyn: Annotated[float, NON_NEGATIVE] = 0.0  # L_dyn = alpha_dyn * ||tau_a - tau_p||^2
    w_dyn: Annotated[float, Range(high=0)] = 0.0  # r_dyn = w_dyn * dt * ||tau_a - tau_p||^2
    # how the paper's r_dyn = w_dyn ||tau_a - tau_p||^2 is read (measured, BENCHMARKS.md "Walking teachers"):
    reward_inside_clip: Annotated[bool, FLAG] = False  # r_dyn joins the env terms before legged_gym's clip at zero, or after it
    reward_dt: Annotated[bool, FLAG] = True  # r_dyn carries the policy period dt like the other terms (the paper writes none)
    reward_reduce: RewardReduction = "mean"  # ||tau_a - tau_p||^2 summed over the 12 joints (the norm, "sum") or "mean"


@dataclass
class RunConfig:
    config: Annotated[str, Checked("a configuration name; presets.resolve refuses others")] = "with_aux"
    profile: Annotated[str, Checked("a profile name; presets.resolve refuses others")] = "cpu"
    seed: Annotated[int, NON_NEGATIVE] = 0
    iterations: Annotated[int, AT_LEAST_ONE] = 300
    save_interval: Annotated[int, AT_LEAST_ONE] = 25  # checkpoint every N iterations (and at the end)
    experiment: Annotated[str, Checked("any MLflow experiment name")] = ""  # MLflow experiment; "" -> "idh-<profile>"
    collect_threads: Annotated[int, AT_LEAST_ONE] = 1  # torch threads while MuJoCo steps (2 slowed the loop: BENCHMARKS.md, "Environment throughput")
    update_threads: Annotated[int, AT_LEAST_ONE] = 2  # torch threads during the PPO update
    # the end-of-run walk-check of the run's selected checkpoint at EVALUATION_SEEDS (lab/evaluation/walk_check.py): the
    # gait and falls rollout's policy steps (0: no end-of-run check), its robots and the protocol's policy steps
    gait_eval_steps: Annotated[int, NON_NEGATIVE] = 250
    gait_eval_envs: Annotated[int, AT_LEAST_ONE] = 256
    protocol_eval_steps: Annotated[int, AT_LEAST_ONE] = 1500
    # which checkpoint is the run's policy (lab/training/checkpoint_selection.py): "last", or "validation": from the
    # iteration the curricula end at, every validation_every-th iteration's checkpoint (and the last) is
    # walk-checked at validation_seed (never near EVALUATION_SEEDS) with validation_robots protocol robots at
    # once; the first that walks is the run's policy and the run stops there; else the best-scoring one
    select_checkpoint: CheckpointSelection = "last"
    validation_seed: Annotated[int, NON_NEGATIVE] = 100
    # 16: a checkpoint passes only when every one of 16 robots tracks (3 let a 92%-of-robots policy through: BENCHMARKS.md, v23)
    validation_robots: Annotated[int, AT_LEAST_ONE] = 16
    validation_every: Annotated[int, AT_LEAST_ONE] = 20
    stop_at_tracking: Annotated[float, UNIT] = 0.0  # > 0: end the run after the first iteration whose tracking fraction reaches it
    # torch device of the policy and PPO (rsl-rl's runner): cpu or cuda[:N]. The env's tensors live with its
    # physics (env.backend=batch: the CPU; warp: env.warp.device); `lab train --device` sets both
    device: Annotated[str, Checked("cpu or cuda[:N]; presets.check_device checks it")] = "cpu"


@dataclass
class TrainConfig:
    env: EnvConfig = field(default_factory=EnvConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    idh: IDHConfig = field(default_factory=IDHConfig)
    run: RunConfig = field(default_factory=RunConfig)

    def to_dict(self) -> dict:
        return asdict(self)
