"""The one place a TrainConfig becomes rsl-rl-lib's train-config dict."""

from __future__ import annotations

from lab.config.schema import TrainConfig

ACTOR_CLASS = "trainers.ppo.idh_actor:IDHActor"
ALGORITHM_CLASS = "trainers.ppo.idh_ppo:IDHPPO"
MIRROR_FUNCTION = "trainers.env.symmetry:augment_with_mirror"


def to_rsl_rl(cfg: TrainConfig, logger: dict | None = None) -> dict:
    """rsl-rl 5.5.1 OnPolicyRunner config; ``logger`` is the LogWriter dict (class_name + kwargs)."""
    p, pol = cfg.ppo, cfg.policy
    return {
        "num_steps_per_env": p.num_steps_per_env,
        "save_interval": cfg.run.save_interval,
        "obs_groups": {"actor": ["policy", "privileged"], "critic": ["critic"]},
        "actor": {
            "class_name": ACTOR_CLASS,
            "hidden_dims": list(pol.actor_hidden),
            "activation": pol.activation,
            "obs_normalization": pol.obs_normalization,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": p.init_noise_std,
                                 "std_type": "scalar"},
            "privileged_group": "privileged",
            "encoder_dims": list(pol.encoder_hidden),
            "latent_dim": pol.latent_dim,
            "num_torques": 12 if cfg.idh.head else 0,
        },
        "critic": {"class_name": "MLPModel", "hidden_dims": list(pol.critic_hidden), "activation": pol.activation,
                   "obs_normalization": pol.obs_normalization},
        "algorithm": {
            "class_name": ALGORITHM_CLASS,
            "num_learning_epochs": p.num_learning_epochs,
            "num_mini_batches": p.num_mini_batches,
            "clip_param": p.clip_param,
            "gamma": p.gamma,
            "lam": p.lam,
            "value_loss_coef": p.value_loss_coef,
            "entropy_coef": p.entropy_coef,
            "learning_rate": p.learning_rate,
            "max_grad_norm": p.max_grad_norm,
            "schedule": p.schedule,
            "desired_kl": p.desired_kl,
            "use_clipped_value_loss": p.use_clipped_value_loss,
            "noise_std_cap": list(p.noise_std_cap),
            "noise_std_cap_iterations": list(p.noise_std_cap_iterations),
            "alpha_dyn": cfg.idh.alpha_dyn,
            "w_dyn": cfg.idh.w_dyn,
            "reward_inside_clip": cfg.idh.reward_inside_clip,
            "reward_dt": cfg.idh.reward_dt,
            "reward_reduce": cfg.idh.reward_reduce,
            "dt": cfg.env.dt,
            "update_threads": cfg.run.update_threads,
            "symmetry_cfg": ({"data_augmentation_func": MIRROR_FUNCTION, "use_data_augmentation": True,
                              "use_mirror_loss": False, "mirror_loss_coeff": 0.0}
                             if p.symmetry_augmentation else None),
        },
        "logger": logger or "tensorboard",
        "multi_gpu": None,
        "check_for_nan": True,
        "run_name": f"{cfg.run.config}-s{cfg.run.seed}",
    }
