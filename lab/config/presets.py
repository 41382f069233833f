"""Named configurations (the paper's three) and profiles (paper, cpu, smoke); ``resolve`` builds a TrainConfig."""

from __future__ import annotations

import dataclasses

import torch

from lab.config.overrides import apply_override
from lab.config.schema import EVALUATION_SEEDS, TrainConfig, experiment_name
from trainers.env.symmetry import GRID_SIDE
from trainers.errors import UserInputError
from trainers.fields import check_fields
from trainers.ppo.noise_cap import check_noise_std_cap

# The paper's configurations: baseline (no head), dynamics reward without / with the auxiliary loss.
CONFIGURATIONS: dict[str, dict] = {
    "baseline": {"head": False, "alpha_dyn": 0.0, "w_dyn": 0.0},
    "no_aux": {"head": True, "alpha_dyn": 0.0, "w_dyn": -5e-4},
    "with_aux": {"head": True, "alpha_dyn": 3e-4, "w_dyn": -1e-2},
}


def _paper(cfg: TrainConfig) -> None:
    """Isaac Gym scale: the paper's terrain (smooth and rough slopes, 10 levels, curriculum), 4096 envs,
    5000 iterations, legged_gym PPO."""
    cfg.env.num_envs = 4096
    cfg.env.terrain.kind = "rough"
    cfg.env.terrain.mix = "paper"
    cfg.run.iterations = 5000
    cfg.run.save_interval = 100


def _cpu_plain(cfg: TrainConfig) -> None:
    """2-core machine: flat ground, 1024 envs; the paper's networks, rewards and randomization from the
    first iteration, no curricula (the `cpu` profile before its curricula; it stands, BENCHMARKS.md)."""
    cfg.env.num_envs = 1024
    cfg.env.terrain.kind = "flat"
    cfg.run.iterations = 300
    cfg.run.save_interval = 25


def _cpu(cfg: TrainConfig) -> None:
    """`cpu_plain` with the curricula that make the paper's actuator net learn on 2 cores (BENCHMARKS.md,
    "Walking teachers"), 768 envs: a stiffness warm start (kp_a 20 / kd_a 0.5 annealed to 0 over iterations
    70-130), randomization ranges from nominal to the paper's over iterations 130-230, penalties ramped in over
    iterations 0-100, empirical observation normalization (actor, privileged encoder, critic), the two-sided
    linear-velocity term with a sharper lateral kernel (exp(-e_x^2 / 0.25 - e_y^2 / 0.1)), lateral commands
    +-0.5 m/s and a contact-point slip penalty (`feet_contact_slip`, weight -1, shaping outside the paper's
    table). Ends at the paper's actuator, ranges and 16 weights. The run's policy is chosen on validation
    robots (seed 100, never the evaluation seeds): from iteration 240 every 20th checkpoint is walk-checked on
    16 robots, and training stops at the first at which all 16 walk; 400 iterations at most (BENCHMARKS.md, v23)."""
    _cpu_plain(cfg)
    cfg.env.num_envs = 768
    cfg.run.iterations = 400
    cfg.run.save_interval = 20
    cfg.run.select_checkpoint = "validation"
    cfg.policy.obs_normalization = True
    cur = cfg.env.curriculum
    cur.assist_kp, cur.assist_kd, cur.assist_iterations = 20.0, 0.5, (70, 130)
    cur.dr_scale_start, cur.dr_iterations = 0.0, (130, 230)
    cur.penalty_scale_start, cur.penalty_iterations = 0.0, (0, 100)
    cfg.env.rewards.lin_vel_form = "two_sided"
    cfg.env.rewards.tracking_lateral_sigma = 0.1
    cfg.env.commands.lin_vel_y = (-0.5, 0.5)
    cfg.env.rewards.weights["feet_contact_slip"] = -1.0


def _cpu_pd(cfg: TrainConfig) -> None:
    """`cpu_plain` with a stiff plain PD (kp 40, kd 1) and no domain randomization: the setup that tracks its
    commands on 2 cores in ~5.5-7 minutes, feet sliding under load (BENCHMARKS.md, "Training"); not
    the paper's actuator or randomization."""
    _cpu_plain(cfg)
    cfg.env.robot.actuator = "pd"
    cfg.env.robot.kp, cfg.env.robot.kd = 40.0, 1.0
    cfg.env.randomization.enabled = False


def _demo(cfg: TrainConfig) -> None:
    """`make demo`: a few minutes per configuration on 2 cores; shows the pipeline, not converged gaits."""
    cfg.env.num_envs = 256
    cfg.env.terrain.kind = "flat"
    cfg.run.iterations = 60
    cfg.run.save_interval = 20
    cfg.run.gait_eval_steps = 100
    cfg.run.gait_eval_envs = 64
    cfg.run.protocol_eval_steps = 500


def _smoke(cfg: TrainConfig) -> None:
    """Tests: tens of envs, a few iterations, short rollouts."""
    cfg.env.num_envs = 16
    cfg.env.terrain.kind = "flat"
    cfg.ppo.num_steps_per_env = 8
    cfg.ppo.num_mini_batches = 2
    cfg.ppo.num_learning_epochs = 2
    cfg.env.episode_length_s = 0.3  # 15 steps: episodes end within the first iterations
    cfg.run.iterations = 3
    cfg.run.save_interval = 1
    cfg.run.gait_eval_steps = 20
    cfg.run.gait_eval_envs = 4
    cfg.run.protocol_eval_steps = 20


# run keys that name a run (its record, MLflow tags): set by these flags of `lab train`, never by --set
FLAG_KEYS = {"run.config": "--config", "run.profile": "--profile", "run.seed": "--seed"}

PROFILES = {"paper": _paper, "cpu": _cpu, "cpu_plain": _cpu_plain, "cpu_pd": _cpu_pd, "demo": _demo, "smoke": _smoke}


def resolve(config: str, profile: str = "cpu", seed: int = 0, overrides: list[str] | tuple[str, ...] = (),
            robot_xml: str | None = None) -> TrainConfig:
    """Configuration + profile + seed + ``--set`` overrides -> a validated TrainConfig."""
    if config not in CONFIGURATIONS:
        raise UserInputError(f"unknown configuration {config!r}; choose one of {', '.join(CONFIGURATIONS)}")
    if profile not in PROFILES:
        raise UserInputError(f"unknown profile {profile!r}; choose one of {', '.join(PROFILES)}")
    cfg = TrainConfig()
    PROFILES[profile](cfg)
    for key, value in CONFIGURATIONS[config].items():
        setattr(cfg.idh, key, value)
    cfg.run.config, cfg.run.profile, cfg.run.seed = config, profile, seed
    cfg.env.seed = seed
    if robot_xml is not None:
        cfg.env.robot.xml = robot_xml
    for assignment in overrides:
        flag = FLAG_KEYS.get(assignment.split("=", 1)[0].strip())
        if flag:
            raise UserInputError(f"--set {assignment}: this key is the run's {flag} (recorded with the run); "
                                 f"use {flag} instead")
        apply_override(cfg, assignment)
    if not cfg.run.experiment:
        cfg.run.experiment = experiment_name(cfg.run.profile)
    validate(cfg)
    return cfg


def check_device(name: str, key: str) -> None:
    """One line when ``name`` (the value of config key ``key``) is not a torch device this machine has."""
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError):
        raise UserInputError(f"{key} {name!r} is not a device name; use cpu, cuda or cuda:N") from None
    if device.type not in ("cpu", "cuda"):
        raise UserInputError(f"{key} {name!r}: only cpu and cuda[:N] are supported")
    if device.type == "cuda" and not torch.cuda.is_available():
        raise UserInputError(f"{key}={name}: this torch sees no CUDA device (no GPU here, or the CPU-only torch "
                             f"of `make setup`); use cpu, or a CUDA build of torch on a GPU machine (docs/environment.md, physics backends)")
    if device.type == "cuda" and (device.index or 0) >= torch.cuda.device_count():
        raise UserInputError(f"{key}={name}: this machine has {torch.cuda.device_count()} CUDA device(s)")


def check_walk_check(run) -> None:
    """One line for end-of-run check and checkpoint-selection settings (``RunConfig``) that cannot work."""
    if run.select_checkpoint != "validation":
        return
    # the walk-check uses env seeds s (protocol), s + 1 (gait) and s + 3 (training commands): keep the validation
    # seed's off the evaluation seeds'
    judged = {s + k for s in EVALUATION_SEEDS for k in (0, 1, 3)}
    clash = sorted({run.validation_seed + k for k in (0, 1, 3)} & judged)
    if clash:
        raise UserInputError(f"run.validation_seed {run.validation_seed} shares env seeds {clash} with the "
                             f"evaluation seeds {list(EVALUATION_SEEDS)} that judge a teacher; choose another, e.g. 100")
    if run.validation_every % run.save_interval:
        raise UserInputError(f"run.validation_every ({run.validation_every}) must be a multiple of "
                             f"run.save_interval ({run.save_interval}): only saved checkpoints are validated")


def validate(cfg: TrainConfig) -> None:
    """One line for a field outside its declaration (``trainers.fields``, beside each field) or settings that
    do not fit together."""
    cfg.env.validate()  # its own fields' declarations first, then how they fit together
    for section in dataclasses.fields(cfg):  # the other sections' declarations (ppo, policy, idh, run)
        if section.name != "env":
            check_fields(getattr(cfg, section.name), section.name + ".")
    check_device(cfg.run.device, "run.device")
    if cfg.env.backend == "warp":  # the env's tensors are warp's arrays: torch must reach that device too
        check_device(cfg.env.warp.device, "env.warp.device")
    if not cfg.idh.head and (cfg.idh.alpha_dyn != 0 or cfg.idh.w_dyn != 0):
        raise UserInputError("idh.alpha_dyn and idh.w_dyn need the ID head (idh.head=true)")
    grid = tuple(cfg.env.terrain.foot_height_grid)
    if cfg.ppo.symmetry_augmentation and (len(grid) != GRID_SIDE or grid != tuple(-g for g in reversed(grid))):
        raise UserInputError(f"ppo.symmetry_augmentation needs a mirror-symmetric {GRID_SIDE}-point "
                             f"env.terrain.foot_height_grid (e.g. -0.1,0,0.1), got {grid}")
    check_walk_check(cfg.run)
    problem = check_noise_std_cap(tuple(cfg.ppo.noise_std_cap), tuple(cfg.ppo.noise_std_cap_iterations))
    if problem:
        raise UserInputError(problem)
    if cfg.ppo.num_steps_per_env * cfg.env.num_envs < cfg.ppo.num_mini_batches:
        raise UserInputError("ppo.num_mini_batches exceeds the rollout size (envs x steps)")
