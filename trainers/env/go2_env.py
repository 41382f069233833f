"""The batched GO2 environment: every env a row of a ``mujoco.batch.Batch`` shard; rsl-rl's VecEnv.

One policy step (50 Hz) = ``decimation`` physics substeps (200 Hz). Each substep the actuator model
(net, PD or the reference plant) turns e = q_des - q + motor offset and dq into torques for all envs of
a shard at once (one shard per thread, see sharded_batch.py); torques are scaled by motor strength and
clipped to the motor limits. After the substeps:
non-finite states are found and reset (counted in extras), rewards and terminations are computed,
finished envs are reset (each alone: others are untouched), observations are built.

The env's math (kinematics, rewards, terminations, resets, observations, curricula) is torch in float64 on
the physics backend's device (issue 14: one copy of the math for either backend): the CPU for ``batch``
(MuJoCo C), warp's device for ``warp``. The backend hands the env torch tensors of its own memory; after the
substeps the env copies qpos, qvel and sensordata into its own tensors (``_pull``: a copy on that device).
The substep loop (actuator model, clipping, ctrl) runs on the backend's per-shard tensors themselves
(``_substeps``). Random draws come from one numpy generator (``cfg.seed``) and move to the device, so a
seed gives the same streams whatever the device or backend.
Contact and foot sensors are MuJoCo's derived fields, which lag the state by one substep (5 ms).
"""

from __future__ import annotations

import functools
import os
import threading

import mujoco
import numpy as np
import torch
from torch import Tensor

from trainers.actuator.net import ActuatorNetRuntime, load_net
from trainers.actuator.pd import PDActuator
from trainers.actuator.plant import ReferencePlant
from trainers.env import observations as obs_layout
from trainers.env.commands import CommandGenerator
from trainers.env.config import EnvConfig
from trainers.env.curriculum import CurriculumState, assist_gains, dr_scale, next_command_scale, penalty_scale
from trainers.env.randomization import DomainRandomizer
from trainers.env.rewards import StepState, air_time_step, compute_terms, resolve_weights
from trainers.env.scene import compile_scene
from trainers.env.sharded_batch import ShardedBatch
from trainers.env import terminations as T
from trainers.env.terrain import Terrain, TerrainCurriculum
from trainers.errors import UserInputError
from trainers.host import to_host
from trainers.names import (
    ASSIST_KD,
    ASSIST_KP,
    CLIPPED_FRACTION,
    COMMAND_SCALE,
    DR_SCALE,
    EPISODE_LENGTH,
    NAN_RESETS,
    PENALTY_SCALE,
    ENV_TERMS,
    REWARD_TERMS,
    TERMINATIONS_PREFIX,
    TERRAIN_LEVEL,
    UNCLIPPED_REWARD,
    episode_sum_key,
)
from trainers.robot import constants as C
from trainers.rsl_adapter import TensorDict, VecEnv

GRAVITY = 9.81


def _as_index(idx: np.ndarray):
    """A slice when the addresses are contiguous (faster views), else the index array."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


def column_block_reader(idx: np.ndarray, device: torch.device):
    """A function x -> x[:, idx] for column addresses ``idx`` of shape (k,) or (k, m), as a view where it can be.

    (k,) contiguous addresses: a slice. (k, m) whose rows are m contiguous addresses a fixed stride apart (how
    MuJoCo lays out k sensors of the same kind, e.g. the four feet's position, velocity and angular velocity
    interleaved: stride 9, m 3): ``x.narrow(1, start, span).unfold(1, m, stride)``, a (N, k, m) view. Otherwise
    the gather ``x[:, idx]``. A view reads the same numbers as the gather without the copy (an advanced-index
    gather of (1024, 12) costs ~0.1 ms on the 2-core boxes; the view nothing)."""
    idx = np.asarray(idx)
    if idx.ndim == 1:
        cols = _as_index(idx)
        if isinstance(cols, slice):
            return lambda x: x[:, cols]
    elif idx.ndim == 2 and idx.size:
        k, m = idx.shape
        start = int(idx[0, 0])
        stride = int(idx[1, 0] - idx[0, 0]) if k > 1 else m
        regular = stride >= m and np.array_equal(idx, start + stride * np.arange(k)[:, None] + np.arange(m)[None, :])
        if regular:
            span = (k - 1) * stride + m
            return lambda x: x.narrow(1, start, span).unfold(1, m, stride)
    addresses = torch.as_tensor(idx, device=device)
    return lambda x: x[:, addresses]


def quat_to_rotmat(q: Tensor) -> Tensor:
    """(N, 4) wxyz unit quaternions -> (N, 3, 3) rotation matrices (body -> world)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return torch.stack([
        torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


def base_frame(R: Tensor, v_world: Tensor) -> Tensor:
    """R^T v: (N, 3) world-frame vectors in the body frames of rotations R (N, 3, 3)."""
    return (R * v_world[:, None, :].transpose(1, 2)).sum(1)


class HostActuator:
    """A numpy actuator model (the reference plant, which also writes actuator logs) behind the substep
    loop's tensors: e, dq in and the torque out cross to the host (views on the CPU)."""

    def __init__(self, model):
        self.model = model

    def reset(self, ids, e: Tensor, dq: Tensor) -> None:
        self.model.reset(ids, to_host(e), to_host(dq))

    def torque(self, e: Tensor, dq: Tensor) -> Tensor:
        return torch.as_tensor(self.model.torque(to_host(e), to_host(dq)), device=e.device)


def make_actuator(cfg: EnvConfig, num_envs: int, torque_limit: np.ndarray, device: torch.device):
    """The actuator model named by ``cfg.robot.actuator``: torque(e, dq) and reset(ids, e, dq) on tensors of
    ``device``."""
    kind = cfg.robot.actuator
    if kind == "net":
        return ActuatorNetRuntime(num_envs, load_net(cfg.robot.actuator_net).net, device)
    if kind == "pd":
        return PDActuator(cfg.robot.kp, cfg.robot.kd)
    vmax = np.array([C.VELOCITY_LIMIT[n] for n in C.JOINT_NAMES])
    return HostActuator(ReferencePlant(num_envs, torque_limit, vmax, seed=cfg.seed))


def env_math(fn):
    """Run an env entry point with autograd off and outside inference mode: the env updates its state tensors
    in place across calls, and tensors made under a caller's ``torch.inference_mode()`` (an eval rollout) would
    be inference tensors that a later in-place update outside it rejects."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with torch.inference_mode(False), torch.no_grad():
            return fn(*args, **kwargs)

    return wrapper


def env_device(cfg: EnvConfig) -> torch.device:
    """Where ``cfg``'s env keeps its tensors: its physics backend's device (batch: the CPU; warp: env.warp.device)."""
    return _indexed(cfg.warp.device) if cfg.backend == "warp" else torch.device("cpu")


def _indexed(device) -> torch.device:
    """``device`` with its index spelled out (cuda -> cuda:0), as warp's devices name themselves."""
    d = torch.device(device)
    return torch.device(d.type, 0) if d.type == "cuda" and d.index is None else d


def make_physics(model: mujoco.MjModel, cfg: EnvConfig):
    """The physics backend named by ``cfg.backend``: batch (ShardedBatch) or warp (WarpBatch), same interface."""
    if cfg.backend == "warp":
        from trainers.env.warp_batch import WarpBatch

        return WarpBatch(model, cfg.num_envs, cfg.warp.device, cfg.warp.nconmax, cfg.warp.njmax)
    return ShardedBatch(model, cfg.num_envs, cfg.nthread or os.cpu_count() or 1, cfg.shards)


class GO2Env(VecEnv):
    """rsl-rl VecEnv over ``cfg.num_envs`` GO2 simulations.

    Observation groups: policy, privileged, critic (inputs; see observations.py) and tau_applied, the
    mean torque applied over the step that led to the observation (N, 12) [N m]: the ID head's training
    label and the dynamics reward's tau_a, never a network input.
    """

    @env_math
    def __init__(self, cfg: EnvConfig, device: str | None = None):
        cfg.validate()
        self.cfg = cfg
        want = env_device(cfg)  # the backend's: the env's tensors live beside its physics state
        if device is not None and _indexed(device) != want:
            raise UserInputError(f"GO2Env device {device!r}: env.backend={cfg.backend} keeps the physics state on "
                                 f"{want}, so the env's tensors live there too; leave the device out, or use "
                                 f"env.backend=warp with env.warp.device={device} for a device-resident env")
        self.num_envs, self.num_actions = cfg.num_envs, 12
        self.dt = cfg.dt
        self.max_episode_length = int(round(cfg.episode_length_s / self.dt))
        self.rng = np.random.default_rng(cfg.seed)
        self.terrain = Terrain.generate(cfg.terrain)
        self.scene = compile_scene(cfg.robot.xml, cfg.sim, self.terrain)
        self.model, idx = self.scene.model, self.scene.index
        if cfg.robot.joint_damping is not None:
            self.model.dof_damping[idx.joint_dof] = cfg.robot.joint_damping
        self.index = idx
        self.sim = make_physics(self.model, cfg)
        self.device = self.sim.device
        dev, f64 = self.device, dict(dtype=torch.float64, device=self.device)
        self._net_done = [threading.Event() for _ in range(self.sim.nshard)]
        self.nthread = self.sim.nthread
        n = self.num_envs
        # the env's (N, ...) state, copied from the physics backend after each step (``_pull``)
        self.qpos, self.qvel = torch.zeros((n, self.model.nq), **f64), torch.zeros((n, self.model.nv), **f64)
        self.sensordata = torch.zeros((n, self.model.nsensordata), **f64)
        # per shard, the state its decimation loop reads and writes: the backend's own tensors
        self._shard_state = [{name: self.sim.views(name)[k] for name in ("qpos", "qvel", "ctrl")}
                             for k in range(self.sim.nshard)]
        self._torque_limit = torch.as_tensor(idx.torque_limit, **f64)
        self._jq, self._jd = _as_index(idx.joint_qpos), _as_index(idx.joint_dof)
        self._sensor = {name: column_block_reader(getattr(idx, name), dev)  # sd -> sd[:, addresses], a view
                        for name in ("foot_pos", "foot_vel", "foot_angvel", "foot_contact", "base_contact",
                                     "thigh_contact", "collision_contact")}
        self.actuators = [make_actuator(cfg, s.stop - s.start, idx.torque_limit, dev) for s in self.sim.slices]
        self.randomizer = DomainRandomizer(cfg.randomization, self.sim, idx, self.num_envs, self.rng,
                                           cfg.sim.timestep, dev)
        self.commands = CommandGenerator(cfg.commands, self.num_envs, self.dt, self.rng, dev)
        self.curriculum = TerrainCurriculum(self.terrain, self.num_envs, self.rng, dev)
        self.weights = resolve_weights(cfg.rewards.weights)
        self._w_dt = torch.tensor([self.weights[t] * self.dt for t in ENV_TERMS], **f64)
        self._is_penalty = self._w_dt < 0
        self.penalty_scale = 1.0  # penalty curriculum: factor on the penalties' weights in the reward
        lo, hi = idx.joint_range[:, 0], idx.joint_range[:, 1]
        mid, half = (lo + hi) / 2, (hi - lo) / 2 * cfg.rewards.soft_dof_pos_limit
        self.soft_q_lower, self.soft_q_upper = torch.as_tensor(mid - half, **f64), torch.as_tensor(mid + half, **f64)
        g = cfg.terrain.foot_height_grid
        self._grid = torch.tensor([(dx, dy) for dx in g for dy in g], **f64)  # (9, 2)
        nz, sc = cfg.noise, cfg.obs_scales
        self._noise_levels = torch.as_tensor(np.concatenate([np.full(12, nz.dof_pos * sc.dof_pos),
                                                             np.full(12, nz.dof_vel * sc.dof_vel),
                                                             np.full(3, nz.gravity)]), **f64)
        self.default_q = torch.as_tensor(self.scene.default_q, **f64)
        self._qpos0 = torch.as_tensor(self.model.qpos0, **f64)
        self.actions = torch.zeros((n, 12), **f64)
        self.actions_prev = torch.zeros((n, 12), **f64)
        self.q_des = self.default_q.repeat(n, 1)
        self.q_des_prev = self.q_des.clone()
        self.q_des_prev2 = self.q_des.clone()
        self.dq_prev = torch.zeros((n, 12), **f64)
        self.tau = torch.zeros((n, 12), **f64)  # mean applied torque of the last policy step
        self.episode_sums = torch.zeros((n, len(ENV_TERMS)), **f64)
        self.foot_air_time = torch.zeros((n, 4), **f64)  # s since each foot's last contact
        self.foot_radius = torch.as_tensor(self.model.geom_size[idx.foot_geoms, 0], **f64)  # (4,) m, the foot spheres
        self.foot_contact_prev = torch.zeros((n, 4), dtype=torch.bool, device=dev)
        self._ep_len = torch.zeros(n, dtype=torch.int64, device=dev)
        self._since_spawn = torch.zeros(n, dtype=torch.int64, device=dev)  # policy steps; never randomized
        self.spawn_xy = torch.zeros((n, 2), **f64)
        self.commanded_distance = torch.zeros(n, **f64)
        self.nan_reset_total = 0
        self.curriculum_state = CurriculumState()  # iteration None: the end state (no assist, full ranges)
        self.assist_kp = self.assist_kd = 0.0
        self._track_term = REWARD_TERMS.index("tracking_lin_vel")
        self._track_sum = self._track_steps = 0.0  # tracking_lin_vel sums / steps of episodes ended this iteration
        self.last_terms: dict[str, Tensor] = {}
        self.extras: dict = {"log": {}}
        self._reset_envs(np.arange(n))
        self._obs = self._compute_observations()

    # ----------------------------------------------------------------------------------------- reset
    def _pull(self, name: str) -> None:
        """Copy state field ``name`` (qpos, qvel, sensordata) of every env from the physics into the env's tensor."""
        self.sim.pull(name, getattr(self, name))

    def _reset_envs(self, ids: np.ndarray) -> None:
        """Reset envs ``ids`` (host indices) to a standing start with new randomization and commands."""
        if len(ids) == 0:
            return
        self.randomizer.draw(ids)
        self.sim.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        k, dev = len(ids), self.device
        rows = torch.as_tensor(ids, dtype=torch.int64, device=dev)
        origin = self.curriculum.origins(rows)
        xy = origin[:, :2]
        if self.curriculum.enabled:
            xy = xy + torch.as_tensor(self.rng.uniform(-1.0, 1.0, (k, 2)), device=dev)
        yaw = torch.as_tensor(self.rng.uniform(-np.pi, np.pi, k), device=dev)
        qpos = self._qpos0.repeat(k, 1)
        qpos[:, :2] = xy
        ground = self.terrain.height_at(xy) if self.curriculum.enabled else torch.zeros_like(yaw)
        qpos[:, 2] = torch.maximum(ground, origin[:, 2]) + self.scene.stand_height + 0.02
        qpos[:, 3], qpos[:, 6] = torch.cos(yaw / 2), torch.sin(yaw / 2)
        q0 = self.default_q + torch.as_tensor(self.rng.uniform(-0.1, 0.1, (k, 12)), device=dev)
        qpos[:, self._jq] = q0
        self.qpos[rows] = qpos
        self.qvel[rows] = 0.0
        self.sim.push("qpos", ids, qpos)
        self.sim.push("qvel", ids, self.qvel[rows])
        self.sim.forward(ids)
        self._pull("sensordata")
        e0 = self.default_q - q0 + self.randomizer.motor_offset[rows]
        for s, local, sel in self.sim.split(ids):
            self.actuators[s].reset(local, e0[sel], torch.zeros_like(e0[sel]))
        self.actions[rows] = 0.0
        self.actions_prev[rows] = 0.0
        self.q_des[rows] = self.default_q
        self.q_des_prev[rows] = self.default_q
        self.q_des_prev2[rows] = self.default_q
        self.dq_prev[rows] = 0.0
        self.tau[rows] = 0.0
        self.episode_sums[rows] = 0.0
        self.foot_air_time[rows] = 0.0
        self.foot_contact_prev[rows] = False
        self._ep_len[rows] = 0
        self._since_spawn[rows] = 0
        self.spawn_xy[rows] = xy
        self.commanded_distance[rows] = 0.0
        self.commands.reset(rows)

    @env_math
    def reset(self) -> tuple[TensorDict, dict]:
        """Reset every env."""
        self._reset_envs(np.arange(self.num_envs))
        self._obs = self._compute_observations()
        return self._obs, {}

    @env_math
    def reset_ids(self, ids) -> None:
        """Reset only envs ``ids`` (others are untouched)."""
        self._reset_envs(np.asarray(ids, dtype=np.int64))
        self._obs = self._compute_observations()

    # ------------------------------------------------------------------------------------------ step
    @env_math
    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        clip = self.cfg.robot.clip_actions
        a = actions.detach().to(self.device, torch.float64).clamp(-clip, clip)
        self.actions_prev.copy_(self.actions)
        self.actions.copy_(a)
        self.q_des_prev2.copy_(self.q_des_prev)
        self.q_des_prev.copy_(self.q_des)
        self.q_des.copy_(self.default_q + self.cfg.robot.action_scale * a)
        self.dq_prev.copy_(self.qvel[:, self._jd])
        self._target = self.q_des + self.randomizer.motor_offset  # the actuator sees q_des + offset - q
        self.tau.zero_()
        for ev in self._net_done:
            ev.clear()
        self.sim.parallel(self._substeps)
        self.tau /= self.cfg.decimation
        for name in ("qpos", "qvel", "sensordata"):
            self._pull(name)
        return self._post_physics()

    def _substeps(self, k: int) -> None:
        """The decimation loop of shard k (runs on that shard's thread): actuator model + physics."""
        rows, batch, actuator = self.sim.slices[k], self.sim.batches[k], self.actuators[k]
        qpos, qvel, ctrl = (self._shard_state[k][name] for name in ("qpos", "qvel", "ctrl"))
        target, strength = self._target[rows], self.randomizer.motor_strength[rows]
        limit, tau_sum = self._torque_limit, self.tau[rows]
        kp_a, kd_a = self.assist_kp, self.assist_kd
        if k > 0:  # stagger: start after shard k-1's first actuator call, so nets overlap physics, not each other
            self._net_done[k - 1].wait()
        try:
            for i in range(self.cfg.decimation):
                e, dq = target - qpos[:, self._jq], qvel[:, self._jd]
                tau = strength * actuator.torque(e, dq)
                if kp_a or kd_a:  # stiffness warm start: tau += kp_a (q_des - q) - kd_a dq
                    tau += kp_a * e - kd_a * dq
                tau.clamp_(-limit, limit)
                if i == 0:
                    self._net_done[k].set()
                ctrl.copy_(tau)
                tau_sum += tau
                batch.step()
        finally:
            self._net_done[k].set()  # an error here must not leave shard k+1 waiting forever

    def _post_physics(self) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """After the substeps: the non-finite guard, the reward, the terminations, the resets of ended
        episodes with their log, the observations."""
        dt = self.dt
        tau_applied = self.tau.clone()  # before resets zero it: the label of this step's transition
        bad, n_bad = self._park_non_finite(tau_applied)
        self._ep_len += 1
        self._since_spawn += 1
        self.commanded_distance += torch.linalg.vector_norm(self.commands.commands[:, :2], dim=1) * dt
        self.commands.step()
        kin = self._kinematics()
        reward, unclipped = self._reward(self._step_state(kin), bad)
        sd, S, rc = self.sensordata, self._sensor, self.cfg.rewards
        contact = T.body_contact(S["base_contact"](sd), S["thigh_contact"](sd), rc.contact_force_threshold,
                                 self.cfg.terminate_on)
        flip = T.flipped(kin["g"])
        timed_out = T.time_out(self._ep_len, self.max_episode_length)
        done = contact | flip | timed_out | bad  # a time-out ends the episode too (not a failure)
        log = {NAN_RESETS: float(n_bad)}
        if rc.clip_total_at_zero:
            log[CLIPPED_FRACTION] = float((unclipped < 0).double().mean())
        self.nan_reset_total += n_bad
        done_rows = torch.nonzero(done).squeeze(1)
        if len(done_rows):
            self._log_episodes(done_rows, T.exclusive_reasons(timed_out, contact, flip, bad), log)
            walked = torch.linalg.vector_norm(self.qpos[done_rows, :2] - self.spawn_xy[done_rows], dim=1)
            self.curriculum.update(done_rows, walked, self.commanded_distance[done_rows])
            self._reset_envs(done_rows.cpu().numpy())
            fresh = self._kinematics(done_rows)
            for key, value in fresh.items():
                kin[key][done_rows] = value
        log[TERRAIN_LEVEL] = float(self.curriculum.level.double().mean())
        log[PENALTY_SCALE] = self.penalty_scale
        log[ASSIST_KP], log[ASSIST_KD] = self.assist_kp, self.assist_kd
        log[DR_SCALE], log[COMMAND_SCALE] = self.randomizer.scale, self.commands.scale
        self._obs = self._compute_observations(kin, tau_applied)
        self.extras = {"time_outs": timed_out & ~bad, "log": log}
        if rc.clip_total_at_zero:  # lets the algorithm add its own terms (r_dyn) before the clip
            self.extras[UNCLIPPED_REWARD] = unclipped.float()
        return self._obs, reward.float(), done, self.extras

    def _park_non_finite(self, tau_applied: Tensor) -> tuple[Tensor, int]:
        """(N,) bool of envs whose physics blew up (NaN/inf, or MuJoCo's own divergence reset) and their count;
        their state is parked at qpos0 so that no NaN reaches the batch's numbers."""
        sd = self.sensordata
        # a row is finite iff its sum is: NaN and inf propagate through the sum (inf - inf is NaN); finite values
        # would have to reach ~1e308 to overflow it, far past MuJoCo's own divergence reset (``unstable``)
        finite = torch.isfinite(self.qpos.sum(1) + self.qvel.sum(1) + sd.sum(1))
        bad = ~finite | torch.as_tensor(self.sim.unstable(), device=self.device)
        n_bad = int(bad.sum())
        if n_bad:
            self.qpos[bad] = self._qpos0
            self.qvel[bad] = 0.0
            sd[bad] = 0.0
            tau_applied[bad] = 0.0
        return bad, n_bad

    def _step_state(self, kin: dict[str, Tensor]) -> StepState:
        """What the reward terms read this step (advances the feet's air-time bookkeeping)."""
        air_time, first_contact, self.foot_air_time = air_time_step(self.foot_air_time, kin["foot_contact"],
                                                                    self.foot_contact_prev, self.dt)
        self.foot_contact_prev = kin["foot_contact"].clone()
        return StepState(
            lin_vel_b=kin["lin_vel_b"], ang_vel_b=kin["ang_vel_b"], projected_gravity=kin["g"],
            base_height=kin["base_height"], commands=self.commands.commands, q=kin["q"], dq=kin["dq"],
            dq_prev=self.dq_prev, tau=self.tau, actions=self.actions, actions_prev=self.actions_prev,
            q_des=self.q_des, q_des_prev=self.q_des_prev, q_des_prev2=self.q_des_prev2,
            foot_contact=kin["foot_contact"], foot_vel=kin["foot_vel"],
            collision_contacts=kin["collision_force"], soft_q_lower=self.soft_q_lower,
            soft_q_upper=self.soft_q_upper, dt=self.dt, foot_air_time=air_time, foot_first_contact=first_contact,
            foot_angvel=kin["foot_angvel"], foot_radius=self.foot_radius,
            foot_clearance=kin["foot_pos"][..., 2] - self.foot_radius - kin["foot_ground"])

    def _reward(self, state: StepState, bad: Tensor) -> tuple[Tensor, Tensor]:
        """(reward, unclipped) (N,): r = sum_i w_i dt r_i, penalties x the penalty scale, clipped at zero when
        configured; adds every term's w_i dt r_i (full weights) to the episode sums. Terms of weight 0 are not
        computed (their column is 0)."""
        rc = self.cfg.rewards
        terms = compute_terms(state, rc, self.weights)
        zeros = torch.zeros_like(state.commands[:, 0])
        term_matrix = torch.stack([terms.get(t, zeros) for t in ENV_TERMS], 1)  # (N, 16 + shaping)
        term_matrix[bad] = 0.0
        weighted = term_matrix * self._w_dt  # r_i * w_i * dt
        self.episode_sums += weighted  # logged with the full weights, whatever the curriculum scale
        scale = self.penalty_scale
        if scale < 1.0:  # penalties x p in the reward (the penalty curriculum)
            unclipped = (weighted * torch.where(self._is_penalty, self._w_dt.new_tensor(scale), 1.0)).sum(1)
        else:
            unclipped = weighted.sum(1)
        self.last_terms = terms
        return (unclipped.clamp(min=0.0) if rc.clip_total_at_zero else unclipped), unclipped

    def _log_episodes(self, done_rows: Tensor, reasons: dict[str, Tensor], log: dict) -> None:
        """Episode sums, lengths and ending reasons of the episodes that end now, into ``log``."""
        for j, term in enumerate(ENV_TERMS):
            if j < len(REWARD_TERMS) or self._w_dt[j] != 0:  # a shaping term is logged when it is on
                log[episode_sum_key(term)] = self.episode_sums[done_rows, j]
        ep_len = self._ep_len[done_rows]
        log[EPISODE_LENGTH] = ep_len.double() * self.dt
        self._track_sum += float(self.episode_sums[done_rows, self._track_term].sum())
        self._track_steps += float(ep_len.sum())
        for reason, mask in reasons.items():
            log[TERMINATIONS_PREFIX + reason] = float(mask[done_rows].double().mean())

    # ---------------------------------------------------------------------------------- observations
    def _kinematics(self, rows=slice(None)) -> dict[str, Tensor]:
        """Base, joint and foot quantities of envs ``rows`` (all by default), from state and sensors. foot_pos,
        foot_vel and foot_angvel are views of the sensordata they were read from (no copy): read them, do not
        write them (the env's one write, resetting envs, puts back the values its re-read sensordata holds)."""
        S, sd, qpos, qvel = self._sensor, self.sensordata[rows], self.qpos[rows], self.qvel[rows]
        R = quat_to_rotmat(qpos[:, 3:7])
        foot_pos = S["foot_pos"](sd)  # (N, 4, 3)
        foot_ground = self.terrain.height_at(foot_pos[..., :2])  # (N, 4)
        foot_contact_data = S["foot_contact"](sd)  # (N, 4, 4): found, force xyz
        return {
            "lin_vel_b": base_frame(R, qvel[:, 0:3]), "ang_vel_b": qvel[:, 3:6].clone(),
            "g": -R[:, 2, :],  # R^T (0, 0, -1)
            "base_height": qpos[:, 2] - foot_ground.mean(1),
            "q": qpos[:, self._jq].clone(), "dq": qvel[:, self._jd].clone(),
            "foot_pos": foot_pos, "foot_vel": S["foot_vel"](sd), "foot_angvel": S["foot_angvel"](sd),
            "foot_ground": foot_ground,
            "foot_contact": foot_contact_data[..., 0] > 0,
            "foot_force": -foot_contact_data[..., 1:4],  # ground reaction on the foot, world frame
            "collision_force": torch.linalg.vector_norm(S["collision_contact"](sd), dim=2),
        }

    def _compute_observations(self, kin: dict[str, Tensor] | None = None,
                              tau_applied: Tensor | None = None) -> TensorDict:
        """Fresh float32 tensors every step (rsl-rl keeps references to earlier observations)."""
        kin = self._kinematics() if kin is None else kin
        tau_applied = self.tau if tau_applied is None else tau_applied
        s, n, r = self.cfg.obs_scales, self.num_envs, self.randomizer
        P = obs_layout.PRIVILEGED_SLICES
        cmd = self.commands.commands
        critic = torch.empty((n, obs_layout.NUM_CRITIC_OBS), dtype=torch.float32, device=self.device)
        clean, priv = critic[:, :obs_layout.NUM_POLICY_OBS], critic[:, obs_layout.NUM_POLICY_OBS:]
        clean[:, 0:12] = (kin["q"] - self.default_q) * s.dof_pos  # float64 math, stored as float32
        clean[:, 12:24] = kin["dq"] * s.dof_vel
        clean[:, 24:27] = kin["g"]
        clean[:, 27:39] = self.actions
        clean[:, 39:41] = cmd[:, :2] * s.lin_vel
        clean[:, 41] = cmd[:, 2] * s.ang_vel
        noisy = clean.clone()
        if self.cfg.noise.enabled:  # uniform in [-level, level] per dimension (observations.py)
            u = torch.as_tensor(self.rng.uniform(-1.0, 1.0, (n, 27)), device=self.device)
            noisy[:, :27] += (u * self._noise_levels).float()
        mg = self.index.mass * GRAVITY
        foot_z = kin["foot_pos"][:, :, 2]
        if self.terrain.heights is None:  # plane at z = 0: every grid sample has the foot's own height
            heights = foot_z.clamp(-1.0, 1.0)[:, :, None].expand(n, 4, 9)
        else:
            foot_xy = kin["foot_pos"][:, :, None, :2] + self._grid[None, None]  # (N, 4, 9, 2)
            heights = (foot_z[:, :, None] - self.terrain.height_at(foot_xy)).clamp(-1.0, 1.0)
        priv[:, P["base_lin_vel"]] = kin["lin_vel_b"] * s.lin_vel
        priv[:, P["base_ang_vel"]] = kin["ang_vel_b"] * s.ang_vel
        priv[:, P["com_displacement"]] = r.com_displacement
        priv[:, P["foot_contact"]] = kin["foot_contact"]
        priv[:, P["foot_contact_force"]] = kin["foot_force"].reshape(n, 12) / mg
        priv[:, P["foot_contact_force_norm"]] = torch.linalg.vector_norm(kin["foot_force"], dim=2) / mg
        priv[:, P["friction"]] = r.friction[:, None]
        priv[:, P["restitution"]] = r.restitution[:, None]
        priv[:, P["foot_terrain_height"]] = heights.reshape(n, 36)
        priv[:, P["motor_strength"]] = r.motor_strength
        privileged = priv.clone(memory_format=torch.contiguous_format)
        reveal = self.cfg.randomization.com_reveal_s
        if reveal > 0:  # the privileged group's COM ramps in after a spawn (config.py); the critic keeps the draw
            share = (self._since_spawn.double() * self.dt / reveal).clamp(max=1.0)
            privileged[:, P["com_displacement"]] = (r.com_displacement * share[:, None]).float()
        return TensorDict({"policy": noisy, "privileged": privileged,
                           "critic": critic, "tau_applied": tau_applied.float()}, batch_size=[n])

    # ------------------------------------------------------------------------------------ curricula
    @env_math
    def begin_iteration(self, iteration: int) -> None:
        """Set the curricula (``env.curriculum``) for training iteration ``iteration``; the runner calls it
        before each iteration's rollout. The command scale moves on the tracking fraction of the episodes
        that ended since the previous call. On the first call every env is reset, so all start under it."""
        c, st = self.cfg.curriculum, self.curriculum_state
        first = st.iteration is None
        if first:
            st.command_scale = c.command_scale_start
        elif iteration > st.iteration:
            w_dt = self._w_dt[self._track_term]  # one step earns at most w dt: the fraction of that maximum
            tracking = (self._track_sum / (w_dt * self._track_steps)) if self._track_steps else None
            st.command_scale = next_command_scale(c, st.command_scale, tracking)
        self._track_sum = self._track_steps = 0.0
        st.iteration = iteration
        self._apply_curriculum()
        if first:
            self.reset()

    def _apply_curriculum(self) -> None:
        st, c = self.curriculum_state, self.cfg.curriculum
        if st.iteration is None:  # not training: the end state
            self.assist_kp = self.assist_kd = 0.0
            self.randomizer.scale = self.commands.scale = self.penalty_scale = 1.0
            return
        self.assist_kp, self.assist_kd = assist_gains(c, st.iteration)
        self.penalty_scale = penalty_scale(c, st.iteration)
        self.randomizer.scale = dr_scale(c, st.iteration)
        self.commands.scale = st.command_scale

    @env_math
    def finish_curriculum(self) -> None:
        """Back to the end state (no assistance, full ranges and commands) and reset every env: how a
        trained policy is evaluated (the end-of-run gait summary)."""
        self.curriculum_state = CurriculumState()
        self._apply_curriculum()
        self.reset()

    @env_math
    def load_curriculum(self, state: dict) -> None:
        """Continue the curricula from a checkpoint's ``CurriculumState.to_dict()`` (``--resume``)."""
        self.curriculum_state = CurriculumState.from_dict(state)
        self._apply_curriculum()
        self.reset()  # every env drawn again under the restored ranges

    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Policy steps since each env's reset (the env's own tensor: rsl-rl may randomize it to desync time-outs)."""
        return self._ep_len

    @episode_length_buf.setter
    @env_math
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self._ep_len.copy_(torch.as_tensor(value))

    def get_observations(self) -> TensorDict:
        return self._obs

    @property
    def num_obs(self) -> dict[str, int]:
        return {"policy": obs_layout.NUM_POLICY_OBS, "privileged": obs_layout.NUM_PRIVILEGED_OBS,
                "critic": obs_layout.NUM_CRITIC_OBS, "tau_applied": 12}
