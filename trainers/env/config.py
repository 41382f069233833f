"""Typed configuration of the GO2 environment (defaults are the paper's where it gives a value)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from trainers.env.rewards import LIN_VEL_FORMS, resolve_weights
from trainers.env.terrain import TerrainConfig
from trainers.errors import UserInputError
from trainers.robot import constants as C
from trainers.robot.model import ContactOptions

MATERIAL_COMBINES = ("average", "foot")  # RandomizationConfig.material_combine


@dataclass
class RobotConfig:
    xml: str | None = None  # GO2 MJCF path; None: the model shipped in trainers/robot/go2.xml
    actuator: str = "net"  # net (actuator network) | pd (plain PD) | plant (the reference plant itself)
    actuator_net: str | None = None  # path of a fitted net; None: the shipped net
    action_scale: float = C.ACTION_SCALE  # q_des = q_default + action_scale * a
    clip_actions: float = 100.0
    kp: float = C.PD_STIFFNESS  # for actuator = pd
    kd: float = C.PD_DAMPING
    # Passive viscous damping of the 12 joints in MuJoCo [N m s/rad]; None keeps the MJCF's (2 in the shipped
    # model, from the Menagerie description). Isaac Gym setups such as the paper's and legged_gym's have
    # none (0): there the actuator model is the whole drive. Measured both ways (BENCHMARKS.md, "Training").
    joint_damping: float | None = None


@dataclass
class CommandConfig:
    mode: str = "ranges"  # ranges (legged_gym-style uniform draws) | protocol (the paper's fixed schedule)
    resample_s: float = 10.0
    lin_vel_x: tuple[float, float] = (-1.0, 1.0)  # m/s
    lin_vel_y: tuple[float, float] = (-1.0, 1.0)  # m/s
    ang_vel_yaw: tuple[float, float] = (-1.0, 1.0)  # rad/s
    small_to_zero: float = 0.2  # planar commands with norm below this become zero (legged_gym)
    standing_fraction: float = 0.0  # share of drawn commands set to (0, 0, 0): standing still (ranges mode)
    # protocol: (duration s, vx, vy, wz) segments, cycled: 0.6 m/s forward, switching to -0.6 and back
    protocol: tuple[tuple[float, float, float, float], ...] = ((5.0, 0.6, 0.0, 0.0), (5.0, -0.6, 0.0, 0.0))


@dataclass
class RewardConfig:
    tracking_sigma: float = 0.25  # sigma_v of the linear-velocity term
    tracking_ang_sigma: float = 0.25  # sigma_omega
    base_height_target: float = 0.25  # m above the terrain under the feet (default pose stands at 0.26 under kp 20)
    soft_dof_pos_limit: float = 0.9  # share of the joint range inside which dof_pos_limits is zero
    contact_force_threshold: float = 0.1  # N: ||F|| > threshold counts as a collision (paper)
    clip_total_at_zero: bool = True  # legged_gym's only_positive_rewards
    # tracking_lin_vel's form: "saturating" (the paper's: 1 at or above the commanded speed along the
    # command) or "two_sided" (legged_gym's exp(-||v_cmd - v_xy||^2 / sigma), which also penalises overspeed
    # and lateral drift). See rewards.tracking_lin_vel.
    lin_vel_form: str = "saturating"
    # the two-sided form's sigma for the lateral error e_y (None: tracking_sigma, legged_gym's); smaller
    # penalises a trot's lateral sway and drift harder than the forward speed error
    tracking_lateral_sigma: float | None = None
    weights: dict[str, float] = field(default_factory=dict)  # overrides of rewards.PAPER_WEIGHTS (before x dt)
    # feet_air_time (shaping, weight 0 unless set): touchdowns pay (t_air - target) [s]
    air_time_target: float = 0.5
    # feet_clearance_speed (shaping, weight 0 unless set): |h* - h| ||v_foot,xy||, h* the swing clearance [m]
    clearance_target: float = 0.08


@dataclass
class NoiseConfig:
    enabled: bool = True
    dof_pos: float = 0.01  # rad, uniform in [-n, n]
    dof_vel: float = 1.5  # rad/s
    gravity: float = 0.05  # on the unit projected-gravity vector


@dataclass
class RandomizationConfig:
    enabled: bool = True
    com_displacement: tuple[float, float] = (-0.15, 0.15)  # m, each axis of the base COM
    motor_strength: tuple[float, float] = (0.9, 1.1)  # x nominal torque, per joint
    motor_offset: tuple[float, float] = (-0.02, 0.02)  # rad, per joint
    friction: tuple[float, float] = (0.05, 4.5)  # foot material's sliding friction
    restitution: tuple[float, float] = (0.0, 0.4)  # foot material's restitution
    # how a foot material meets the ground's (trainers/env/randomization.py): "average" = PhysX's default
    # combine, as in the paper's Isaac Gym (mu = (mu_foot + mu_ground) / 2, e = (e_foot + e_ground) / 2, with
    # legged_gym's terrain material mu 1, e 0); "foot" = the draw is the contact's coefficient itself
    material_combine: str = "average"
    ground_friction: float = 1.0
    ground_restitution: float = 0.0


@dataclass
class CurriculumConfig:
    """Training curricula (trainers/env/curriculum.py): each ends at the paper's setting; an env that is
    never told an iteration (evaluation, replay, export) runs at that end state. Iterations count from 0."""

    # stiffness warm start: tau = actuator(e, dq) + kp_a (q_des - q) - kd_a dq, with kp_a = assist_kp and
    # kd_a = assist_kd up to iteration assist_iterations[0], linearly to exactly 0 at assist_iterations[1]
    assist_kp: float = 0.0  # N m/rad; 0 = no assistance
    assist_kd: float = 0.0  # N m s/rad
    assist_iterations: tuple[int, int] = (0, 0)
    # randomization ranges around their nominal values (COM 0, strength 1, offset 0, the MJCF's foot
    # friction, restitution 0) scaled by dr_scale: dr_scale_start up to dr_iterations[0], linearly to 1
    dr_scale_start: float = 1.0
    dr_iterations: tuple[int, int] = (0, 0)
    # penalty weights in the reward (every negative-weight term and the dynamics reward) x p: p =
    # penalty_scale_start up to penalty_iterations[0], linearly to 1; episode sums are logged with full weights
    penalty_scale_start: float = 1.0
    penalty_iterations: tuple[int, int] = (0, 0)
    # command ranges scaled by c: c starts at command_scale_start and grows by command_scale_step after each
    # iteration whose tracking fraction (share of tracking_lin_vel's maximum) reaches command_threshold
    command_scale_start: float = 1.0
    command_scale_step: float = 0.0
    command_threshold: float = 0.8


@dataclass
class ObsScales:
    dof_pos: float = 1.0
    dof_vel: float = 0.05
    lin_vel: float = 2.0
    ang_vel: float = 0.25


@dataclass
class WarpConfig:
    """The MuJoCo Warp backend (env.backend = "warp"; trainers/env/warp_batch.py)."""
    device: str = "cpu"  # warp's device for the physics: cpu (slow; how the tests run it) or cuda[:N]
    nconmax: int = 32  # contacts preallocated per world (4 feet + collisions; an overflow is an error)
    njmax: int = 128  # constraint rows preallocated per world


BACKENDS = ("batch", "warp")


@dataclass
class EnvConfig:
    num_envs: int = 1024
    seed: int = 0
    episode_length_s: float = 20.0
    decimation: int = 4  # physics substeps per policy step: 0.005 s x 4 = 50 Hz
    nthread: int = 0  # MuJoCo threads; 0: one per core
    shards: int = 2  # Batch shards, each stepped by its own thread, staggered (see sharded_batch.py)
    # physics engine: "batch" (mujoco.batch.Batch on the CPU cores) or "warp" (MuJoCo Warp, env.warp)
    backend: str = "batch"
    warp: WarpConfig = field(default_factory=WarpConfig)
    # what ends an episode besides a flip: "base_thighs" (a base or thigh contact) or "base" (a base contact
    # only, as legged_gym and unitree_rl_gym); thigh contacts are penalised by the collision term either way
    terminate_on: str = "base_thighs"
    sim: ContactOptions = field(default_factory=ContactOptions)
    robot: RobotConfig = field(default_factory=RobotConfig)
    commands: CommandConfig = field(default_factory=CommandConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    obs_scales: ObsScales = field(default_factory=ObsScales)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)

    @property
    def dt(self) -> float:
        """Policy period [s]."""
        return self.sim.timestep * self.decimation

    def validate(self) -> None:
        """Raise UserInputError with one line for an inconsistent config."""
        resolve_weights(self.rewards.weights)  # unknown term names
        if self.num_envs < 1:
            raise UserInputError(f"env.num_envs must be >= 1, got {self.num_envs}")
        if self.decimation < 1:
            raise UserInputError(f"env.decimation must be >= 1, got {self.decimation}")
        if self.robot.actuator == "net" and self.robot.actuator_net and not os.path.isfile(self.robot.actuator_net):
            raise UserInputError(f"env.robot.actuator_net {self.robot.actuator_net!r} does not exist; give a net "
                                 f"file from `lab actuator fit`, or none for the shipped net")
        if self.robot.actuator not in ("net", "pd", "plant"):
            raise UserInputError(f"robot.actuator must be net, pd or plant, got {self.robot.actuator!r}")
        if self.robot.joint_damping is not None and self.robot.joint_damping < 0:
            raise UserInputError(f"robot.joint_damping must be >= 0 or none, got {self.robot.joint_damping}")
        if self.commands.mode not in ("ranges", "protocol"):
            raise UserInputError(f"commands.mode must be ranges or protocol, got {self.commands.mode!r}")
        if self.backend not in BACKENDS:
            raise UserInputError(f"env.backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.warp.nconmax < 1 or self.warp.njmax < 1:
            raise UserInputError(f"env.warp.nconmax and env.warp.njmax must be >= 1, got {self.warp.nconmax}, "
                                 f"{self.warp.njmax}")
        if self.terminate_on not in ("base_thighs", "base"):
            raise UserInputError(f"env.terminate_on must be base_thighs or base, got {self.terminate_on!r}")
        if not self.rewards.air_time_target > 0:
            raise UserInputError(f"env.rewards.air_time_target must be > 0 s, got {self.rewards.air_time_target}")
        if not self.rewards.clearance_target > 0:
            raise UserInputError(f"env.rewards.clearance_target must be > 0 m (the foot's swing clearance), "
                                 f"got {self.rewards.clearance_target}")
        if self.rewards.lin_vel_form not in LIN_VEL_FORMS:
            raise UserInputError(f"env.rewards.lin_vel_form must be saturating or two_sided, "
                                 f"got {self.rewards.lin_vel_form!r}")
        lateral = self.rewards.tracking_lateral_sigma
        if lateral is not None and self.rewards.lin_vel_form != "two_sided":
            raise UserInputError("env.rewards.tracking_lateral_sigma applies to the two-sided linear-velocity term "
                                 "only; add --set env.rewards.lin_vel_form=two_sided or leave it unset")
        if lateral is not None and not lateral > 0:
            raise UserInputError(f"env.rewards.tracking_lateral_sigma must be > 0 (m/s)^2, got {lateral}")
        if not 0.0 <= self.commands.standing_fraction <= 1.0:
            raise UserInputError(f"env.commands.standing_fraction must lie in [0, 1], got {self.commands.standing_fraction}")
        self.curriculum_validate()
        if self.sim.cone not in ("pyramidal", "elliptic"):
            raise UserInputError(f"sim.cone must be pyramidal or elliptic, got {self.sim.cone!r}")
        for name in ("com_displacement", "motor_strength", "motor_offset", "friction", "restitution"):
            lo, hi = getattr(self.randomization, name)
            if lo > hi:
                raise UserInputError(f"randomization.{name} range ({lo}, {hi}) has low > high")
        if not (0.0 <= self.randomization.restitution[0] and self.randomization.restitution[1] < 1.0):
            raise UserInputError("randomization.restitution must lie in [0, 1)")
        rz = self.randomization
        if rz.material_combine not in MATERIAL_COMBINES:
            raise UserInputError(f"env.randomization.material_combine must be one of {', '.join(MATERIAL_COMBINES)}, "
                                 f"got {rz.material_combine!r}")
        if rz.ground_friction < 0 or not 0.0 <= rz.ground_restitution < 1.0:
            raise UserInputError(f"env.randomization.ground_friction must be >= 0 and ground_restitution in [0, 1), "
                                 f"got {rz.ground_friction}, {rz.ground_restitution}")
        self.terrain.validate()

    def curriculum_validate(self) -> None:
        c = self.curriculum
        if c.assist_kp < 0 or c.assist_kd < 0:
            raise UserInputError(f"env.curriculum.assist_kp and assist_kd must be >= 0, got {c.assist_kp}, {c.assist_kd}")
        for name in ("assist_iterations", "dr_iterations", "penalty_iterations"):
            window = getattr(c, name)
            if len(window) != 2 or window[0] < 0 or window[1] < window[0]:
                raise UserInputError(f"env.curriculum.{name} must be [begin, end] with 0 <= begin <= end, got {list(window)}")
        for name in ("dr_scale_start", "command_scale_start", "penalty_scale_start"):
            if not 0.0 <= getattr(c, name) <= 1.0:
                raise UserInputError(f"env.curriculum.{name} must lie in [0, 1], got {getattr(c, name)}")
        if c.command_scale_step < 0 or not 0.0 <= c.command_threshold <= 1.0:
            raise UserInputError("env.curriculum.command_scale_step must be >= 0 and command_threshold in [0, 1]")
