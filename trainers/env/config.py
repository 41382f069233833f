"""Typed configuration of the GO2 environment (defaults are the paper's where it gives a value)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Annotated, Literal

from trainers.env.rewards import LinVelForm, resolve_weights
from trainers.env.terminations import ContactBodies
from trainers.env.terrain import TerrainConfig
from trainers.errors import UserInputError
from trainers.fields import AT_LEAST_ONE, FLAG, NON_NEGATIVE, POSITIVE, UNIT, Checked, Range, check_fields
from trainers.robot import constants as C
from trainers.actuator.net import load_net
from trainers.robot.model import ContactOptions, check_solimp, check_solref

MaterialCombine = Literal["average", "foot"]  # RandomizationConfig.material_combine
Actuator = Literal["net", "pd", "plant"]  # RobotConfig.actuator
CommandMode = Literal["ranges", "protocol"]  # CommandConfig.mode


@dataclass
class RobotConfig:
    xml: Annotated[str | None, Checked("a GO2 MJCF file; trainers.robot.model checks it when it compiles")] = None  # GO2 MJCF path; None: the model shipped in trainers/robot/go2.xml
    actuator: Actuator = "net"  # net (actuator network) | pd (plain PD) | plant (the reference plant itself)
    actuator_net: Annotated[str | None, Checked("a net file of `lab actuator fit`; validate checks it exists")] = None  # path of a fitted net; None: the shipped net
    action_scale: Annotated[float, POSITIVE] = C.ACTION_SCALE  # q_des = q_default + action_scale * a
    clip_actions: Annotated[float, POSITIVE] = 100.0
    kp: Annotated[float, NON_NEGATIVE] = C.PD_STIFFNESS  # for actuator = pd
    kd: Annotated[float, NON_NEGATIVE] = C.PD_DAMPING
    # Passive viscous damping of the 12 joints in MuJoCo [N m s/rad]; None keeps the MJCF's (2 in the shipped
    # model, from the Menagerie description). Isaac Gym setups such as the paper's and legged_gym's have
    # none (0): there the actuator model is the whole drive. Measured both ways (BENCHMARKS.md, "Training").
    joint_damping: Annotated[float | None, NON_NEGATIVE] = None


@dataclass
class CommandConfig:
    mode: CommandMode = "ranges"  # ranges (legged_gym-style uniform draws) | protocol (the paper's fixed schedule)
    resample_s: Annotated[float, POSITIVE] = 10.0
    lin_vel_x: Annotated[tuple[float, float], Range(pair=True)] = (-1.0, 1.0)  # m/s
    lin_vel_y: Annotated[tuple[float, float], Range(pair=True)] = (-1.0, 1.0)  # m/s
    ang_vel_yaw: Annotated[tuple[float, float], Range(pair=True)] = (-1.0, 1.0)  # rad/s
    small_to_zero: Annotated[float, NON_NEGATIVE] = 0.2  # planar commands with norm below this become zero (legged_gym)
    standing_fraction: Annotated[float, UNIT] = 0.0  # share of drawn commands set to (0, 0, 0): standing still (ranges mode)
    # ranges mode: the first round(share x num_envs) envs follow the protocol's schedule instead of the draws (a
    # student's DAgger robots on the deployment's commands, `lab distill --set protocol_share=`); the others' draws
    # are the same as with share 0
    protocol_share: Annotated[float, UNIT] = 0.0
    # protocol: (duration s, vx, vy, wz) segments, cycled: 0.6 m/s forward, switching to -0.6 and back
    protocol: Annotated[tuple[tuple[float, float, float, float], ...],
                        Checked("(duration s > 0, vx, vy, wz) segments; validate checks them")] = ((5.0, 0.6, 0.0, 0.0), (5.0, -0.6, 0.0, 0.0))


@dataclass
class RewardConfig:
    tracking_sigma: Annotated[float, POSITIVE] = 0.25  # sigma_v of the linear-velocity term
    tracking_ang_sigma: Annotated[float, POSITIVE] = 0.25  # sigma_omega
    base_height_target: Annotated[float, POSITIVE] = 0.25  # m above the terrain under the feet (default pose stands at 0.26 under kp 20)
    soft_dof_pos_limit: Annotated[float, Range(0, 1, low_open=True)] = 0.9  # share of the joint range inside which dof_pos_limits is zero
    contact_force_threshold: Annotated[float, NON_NEGATIVE] = 0.1  # N: ||F|| > threshold counts as a collision (paper)
    clip_total_at_zero: Annotated[bool, FLAG] = True  # legged_gym's only_positive_rewards
    # tracking_lin_vel's form: "saturating" (the paper's: 1 at or above the commanded speed along the
    # command) or "two_sided" (legged_gym's exp(-||v_cmd - v_xy||^2 / sigma), which also penalises overspeed
    # and lateral drift). See rewards.tracking_lin_vel.
    lin_vel_form: LinVelForm = "saturating"
    # the two-sided form's sigma for the lateral error e_y (None: tracking_sigma, legged_gym's); smaller
    # penalises a trot's lateral sway and drift harder than the forward speed error
    tracking_lateral_sigma: Annotated[float | None, POSITIVE] = None
    weights: Annotated[dict[str, float], Checked("term -> weight; rewards.resolve_weights refuses unknown terms")] = field(
        default_factory=dict)  # overrides of rewards.PAPER_WEIGHTS (before x dt)
    # feet_air_time (shaping, weight 0 unless set): touchdowns pay (t_air - target) [s]
    air_time_target: Annotated[float, POSITIVE] = 0.5
    # feet_clearance_speed (shaping, weight 0 unless set): |h* - h| ||v_foot,xy||, h* the swing clearance [m]
    clearance_target: Annotated[float, POSITIVE] = 0.08


@dataclass
class NoiseConfig:
    enabled: Annotated[bool, FLAG] = True
    dof_pos: Annotated[float, NON_NEGATIVE] = 0.01  # rad, uniform in [-n, n]
    dof_vel: Annotated[float, NON_NEGATIVE] = 1.5  # rad/s
    gravity: Annotated[float, NON_NEGATIVE] = 0.05  # on the unit projected-gravity vector


@dataclass
class RandomizationConfig:
    enabled: Annotated[bool, FLAG] = True
    com_displacement: Annotated[tuple[float, float], Range(pair=True)] = (-0.15, 0.15)  # m, each axis of the base COM
    # s after a spawn over which the privileged input's COM displacement grows linearly from 0 (nominal) to the
    # draw: a policy trained with it cannot lean on a COM it could not yet have inferred from its history (the
    # student's start-up, lab distill's com_reveal_s); the physics has the draw from the spawn. 0: seen at once
    com_reveal_s: Annotated[float, NON_NEGATIVE] = 0.0
    motor_strength: Annotated[tuple[float, float], Range(0, low_open=True, pair=True)] = (0.9, 1.1)  # x nominal torque, per joint
    motor_offset: Annotated[tuple[float, float], Range(pair=True)] = (-0.02, 0.02)  # rad, per joint
    friction: Annotated[tuple[float, float], Range(0, pair=True)] = (0.05, 4.5)  # foot material's sliding friction
    restitution: Annotated[tuple[float, float], Range(0, 1, high_open=True, pair=True)] = (0.0, 0.4)  # foot material's restitution
    # how a foot material meets the ground's (trainers/env/randomization.py): "average" = PhysX's default
    # combine, as in the paper's Isaac Gym (mu = (mu_foot + mu_ground) / 2, e = (e_foot + e_ground) / 2, with
    # legged_gym's terrain material mu 1, e 0); "foot" = the draw is the contact's coefficient itself
    material_combine: MaterialCombine = "average"
    ground_friction: Annotated[float, NON_NEGATIVE] = 1.0
    ground_restitution: Annotated[float, Range(0, 1, high_open=True)] = 0.0


@dataclass
class CurriculumConfig:
    """Training curricula (trainers/env/curriculum.py): each ends at the paper's setting; an env that is
    never told an iteration (evaluation, replay, export) runs at that end state. Iterations count from 0."""

    # stiffness warm start: tau = actuator(e, dq) + kp_a (q_des - q) - kd_a dq, with kp_a = assist_kp and
    # kd_a = assist_kd up to iteration assist_iterations[0], linearly to exactly 0 at assist_iterations[1]
    assist_kp: Annotated[float, NON_NEGATIVE] = 0.0  # N m/rad; 0 = no assistance
    assist_kd: Annotated[float, NON_NEGATIVE] = 0.0  # N m s/rad
    assist_iterations: Annotated[tuple[int, int], Range(0, pair=True)] = (0, 0)
    # randomization ranges around their nominal values (COM 0, strength 1, offset 0, the MJCF's foot
    # friction, restitution 0) scaled by dr_scale: dr_scale_start up to dr_iterations[0], linearly to 1
    dr_scale_start: Annotated[float, UNIT] = 1.0
    dr_iterations: Annotated[tuple[int, int], Range(0, pair=True)] = (0, 0)
    # penalty weights in the reward (every negative-weight term and the dynamics reward) x p: p =
    # penalty_scale_start up to penalty_iterations[0], linearly to 1; episode sums are logged with full weights
    penalty_scale_start: Annotated[float, UNIT] = 1.0
    penalty_iterations: Annotated[tuple[int, int], Range(0, pair=True)] = (0, 0)
    # command ranges scaled by c: c starts at command_scale_start and grows by command_scale_step after each
    # iteration whose tracking fraction (share of tracking_lin_vel's maximum) reaches command_threshold
    command_scale_start: Annotated[float, UNIT] = 1.0
    command_scale_step: Annotated[float, NON_NEGATIVE] = 0.0
    command_threshold: Annotated[float, UNIT] = 0.8


@dataclass
class ObsScales:
    dof_pos: Annotated[float, POSITIVE] = 1.0
    dof_vel: Annotated[float, POSITIVE] = 0.05
    lin_vel: Annotated[float, POSITIVE] = 2.0
    ang_vel: Annotated[float, POSITIVE] = 0.25


@dataclass
class WarpConfig:
    """The MuJoCo Warp backend (env.backend = "warp"; trainers/env/warp_batch.py)."""
    device: Annotated[str, Checked("cpu or cuda[:N]; lab's presets.check_device checks it")] = "cpu"  # warp's device for the physics: cpu (slow; how the tests run it) or cuda[:N]
    nconmax: Annotated[int, AT_LEAST_ONE] = 32  # contacts preallocated per world (4 feet + collisions; an overflow is an error)
    njmax: Annotated[int, AT_LEAST_ONE] = 128  # constraint rows preallocated per world


Backend = Literal["batch", "warp"]


@dataclass
class EnvConfig:
    num_envs: Annotated[int, AT_LEAST_ONE] = 1024
    seed: Annotated[int, NON_NEGATIVE] = 0
    episode_length_s: Annotated[float, POSITIVE] = 20.0
    decimation: Annotated[int, AT_LEAST_ONE] = 4  # physics substeps per policy step: 0.005 s x 4 = 50 Hz
    nthread: Annotated[int, NON_NEGATIVE] = 0  # MuJoCo threads; 0: one per core
    shards: Annotated[int, AT_LEAST_ONE] = 2  # Batch shards, each stepped by its own thread, staggered (see sharded_batch.py)
    # physics engine: "batch" (mujoco.batch.Batch on the CPU cores) or "warp" (MuJoCo Warp, env.warp)
    backend: Backend = "batch"
    warp: WarpConfig = field(default_factory=WarpConfig)
    # what ends an episode besides a flip: "base_thighs" (a base or thigh contact) or "base" (a base contact
    # only, as legged_gym and unitree_rl_gym); see terminations.body_contact
    terminate_on: ContactBodies = "base_thighs"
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
        """Raise UserInputError with one line for a field outside its declaration (``trainers.fields``) or
        fields that do not fit together."""
        check_fields(self, "env.")
        resolve_weights(self.rewards.weights)  # unknown term names
        if self.robot.actuator == "net" and self.robot.actuator_net and not os.path.isfile(self.robot.actuator_net):
            raise UserInputError(f"env.robot.actuator_net {self.robot.actuator_net!r} does not exist; give a net "
                                 f"file from `lab actuator fit`, or none for the shipped net")
        if self.rewards.tracking_lateral_sigma is not None and self.rewards.lin_vel_form != "two_sided":
            raise UserInputError("env.rewards.tracking_lateral_sigma applies to the two-sided linear-velocity term "
                                 "only; add --set env.rewards.lin_vel_form=two_sided or leave it unset")
        for segment in self.commands.protocol:
            if len(segment) != 4 or not all(math.isfinite(v) for v in segment) or not segment[0] > 0:
                raise UserInputError(f"env.commands.protocol segments are (duration s > 0, vx, vy, wz), got "
                                     f"{list(segment)}")
        check_solimp(self.sim.solimp)
        check_solref(self.sim.solref)
        self.terrain.validate()

    def check_files(self) -> None:
        """One line unless the robot model parses, has every joint, foot and body the env needs and compiles,
        and, with the net actuator, the net file loads: the files a training reads, checked before anything is created."""
        from trainers.env.scene import compile_scene
        from trainers.env.terrain import Terrain

        compile_scene(self.robot.xml, self.sim, Terrain.generate(TerrainConfig(kind="flat")))  # parses, checks, compiles
        if self.robot.actuator == "net":
            load_net(self.robot.actuator_net)
