"""Typed training configuration: env (trainers.env.config), PPO, policy networks, ID head, run.

A ``TrainConfig`` is resolved once (``presets.resolve``: configuration + profile + seed + overrides) and
turned into rsl-rl's dict in one place (``rsl.to_rsl_rl``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from trainers.env.config import EnvConfig

EVALUATION_SEEDS = (0, 1, 2)  # the walk-check seeds that judge a teacher (lab/walk_check.py); selection never uses them
INFO_PROTOCOL_ROBOTS = 64  # robots of walk-check's many-robot protocol, shown beside the one-robot verdict (not part of it)
CHECKPOINT_SELECTIONS = ("last", "validation")  # RunConfig.select_checkpoint



def experiment_name(profile: str) -> str:
    """The MLflow experiment of a profile's runs when ``run.experiment`` is empty: ``idh-<profile>``."""
    return f"idh-{profile}"

@dataclass
class PPOConfig:
    """legged_gym's PPO settings (the paper trains on legged_gym)."""

    num_steps_per_env: int = 24
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.01
    learning_rate: float = 1e-3
    max_grad_norm: float = 1.0
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    use_clipped_value_loss: bool = True
    init_noise_std: float = 1.0
    # exploration-noise cap (trainers/ppo/noise_cap.py): the action std is clamped to at most c, with c =
    # noise_std_cap[0] at iteration noise_std_cap_iterations[0], linearly to noise_std_cap[1] at [1]; no cap
    # before [0] or with (0, 0)
    noise_std_cap: tuple[float, float] = (0.0, 0.0)
    noise_std_cap_iterations: tuple[int, int] = (0, 0)
    # left-right mirror augmentation (rsl-rl's symmetry_cfg, trainers/env/symmetry.py): every mini-batch
    # is doubled with its mirrored observations, actions and torque labels (Mittal et al., ICRA 2024)
    symmetry_augmentation: bool = False


@dataclass
class PolicyConfig:
    """The paper's architecture table; latent_dim (n_l) is not given there: 16 by default."""

    actor_hidden: tuple[int, ...] = (512, 256, 128)
    critic_hidden: tuple[int, ...] = (512, 256, 128)
    encoder_hidden: tuple[int, ...] = (256, 128)
    latent_dim: int = 16
    activation: str = "elu"
    # empirical mean/std normalization of the actor's policy observations and privileged vector and of the
    # critic's input (rsl-rl's EmpiricalNormalization); exports and students carry the normalizers
    obs_normalization: bool = False


@dataclass
class IDHConfig:
    """Intrinsic Dynamics head: ``head`` adds n_tau = 12 output rows; coefficients of loss and reward."""

    head: bool = True
    alpha_dyn: float = 0.0  # L_dyn = alpha_dyn * ||tau_a - tau_p||^2 (>= 0)
    w_dyn: float = 0.0  # r_dyn = w_dyn * dt * ||tau_a - tau_p||^2 (<= 0)
    # how the paper's r_dyn = w_dyn ||tau_a - tau_p||^2 is read (measured, BENCHMARKS.md "Walking teachers"):
    reward_inside_clip: bool = False  # r_dyn joins the env terms before legged_gym's clip at zero, or after it
    reward_dt: bool = True  # r_dyn carries the policy period dt like the other terms (the paper writes none)
    reward_reduce: str = "mean"  # ||tau_a - tau_p||^2 summed over the 12 joints (the norm, "sum") or "mean"


@dataclass
class RunConfig:
    config: str = "with_aux"
    profile: str = "cpu"
    seed: int = 0
    iterations: int = 300
    save_interval: int = 25  # checkpoint every N iterations (and at the end)
    experiment: str = ""  # MLflow experiment; "" -> "idh-<profile>"
    collect_threads: int = 1  # torch threads while MuJoCo steps (2 slowed the loop: BENCHMARKS.md, "Environment throughput")
    update_threads: int = 2  # torch threads during the PPO update
    # the end-of-run walk-check of the run's selected checkpoint at EVALUATION_SEEDS (lab/walk_check.py): the
    # gait and falls rollout's policy steps (0: no end-of-run check), its robots and the protocol's policy steps
    gait_eval_steps: int = 250
    gait_eval_envs: int = 256
    protocol_eval_steps: int = 1500
    # which checkpoint is the run's policy (lab/checkpoint_selection.py): "last", or "validation": from the
    # iteration the curricula end at, every validation_every-th iteration's checkpoint (and the last) is
    # walk-checked at validation_seed (never near EVALUATION_SEEDS) with validation_robots protocol robots at
    # once; the first that walks is the run's policy and the run stops there; else the best-scoring one
    select_checkpoint: str = "last"
    validation_seed: int = 100
    validation_robots: int = 3
    validation_every: int = 20
    stop_at_tracking: float = 0.0  # > 0: end the run after the first iteration whose tracking fraction reaches it
    # torch device of the policy and PPO (rsl-rl's runner): cpu or cuda[:N]. The env's tensors live with its
    # physics (env.backend=batch: the CPU; warp: env.warp.device); `lab train --device` sets both
    device: str = "cpu"


@dataclass
class TrainConfig:
    env: EnvConfig = field(default_factory=EnvConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    idh: IDHConfig = field(default_factory=IDHConfig)
    run: RunConfig = field(default_factory=RunConfig)

    def to_dict(self) -> dict:
        return asdict(self)
