"""The batched GO2 environment: every env a row of a ``mujoco.batch.Batch`` shard; rsl-rl's VecEnv.

One policy step (50 Hz) = ``decimation`` physics substeps (200 Hz). Each substep the actuator model
(net, PD or the reference plant) turns e = q_des - q + motor offset and dq into torques for all envs of
a shard at once (one shard per thread, see sharded_batch.py); torques are scaled by motor strength and
clipped to the motor limits. After the substeps:
non-finite states are found and reset (counted in extras), rewards and terminations are computed,
finished envs are reset (each alone: others are untouched), observations are built.

State lives in numpy (views of the Batch's rows); only observations, rewards and dones become torch.
Contact and foot sensors are MuJoCo's derived fields, which lag the state by one substep (5 ms).
"""

from __future__ import annotations

import os
import threading

import mujoco
import numpy as np
import torch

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
from trainers.env.terrain import Terrain, TerrainCurriculum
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


def quat_to_rotmat(q: np.ndarray) -> np.ndarray:
    """(N, 4) wxyz unit quaternions -> (N, 3, 3) rotation matrices (body -> world)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


def make_actuator(cfg: EnvConfig, num_envs: int, torque_limit: np.ndarray):
    """The actuator model named by ``cfg.robot.actuator``."""
    kind = cfg.robot.actuator
    if kind == "net":
        return ActuatorNetRuntime(num_envs, load_net(cfg.robot.actuator_net).net)
    if kind == "pd":
        return PDActuator(cfg.robot.kp, cfg.robot.kd)
    vmax = np.array([C.VELOCITY_LIMIT[n] for n in C.JOINT_NAMES])
    return ReferencePlant(num_envs, torque_limit, vmax, seed=cfg.seed)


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

    def __init__(self, cfg: EnvConfig, device: str = "cpu"):
        cfg.validate()
        self.cfg, self.device = cfg, device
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
        self._net_done = [threading.Event() for _ in range(self.sim.nshard)]
        self.nthread = self.sim.nthread
        n = self.num_envs
        # full (N, ...) copies of the state the env reads, refreshed from the shards after physics
        self.qpos, self.qvel = np.zeros((n, self.model.nq)), np.zeros((n, self.model.nv))
        self.sensordata = np.zeros((n, self.model.nsensordata))
        self._jq, self._jd = _as_index(idx.joint_qpos), _as_index(idx.joint_dof)
        self.actuators = [make_actuator(cfg, s.stop - s.start, idx.torque_limit) for s in self.sim.slices]
        self.randomizer = DomainRandomizer(cfg.randomization, self.sim, idx, self.num_envs, self.rng,
                                           cfg.sim.timestep)
        self.commands = CommandGenerator(cfg.commands, self.num_envs, self.dt, self.rng)
        self.curriculum = TerrainCurriculum(self.terrain, self.num_envs, self.rng)
        self.weights = resolve_weights(cfg.rewards.weights)
        self._w_dt = np.array([self.weights[t] * self.dt for t in ENV_TERMS])
        self._is_penalty = self._w_dt < 0
        self.penalty_scale = 1.0  # penalty curriculum: factor on the penalties' weights in the reward
        lo, hi = idx.joint_range[:, 0], idx.joint_range[:, 1]
        mid, half = (lo + hi) / 2, (hi - lo) / 2 * cfg.rewards.soft_dof_pos_limit
        self.soft_q_lower, self.soft_q_upper = mid - half, mid + half
        g = cfg.terrain.foot_height_grid
        self._grid = np.array([(dx, dy) for dx in g for dy in g])  # (9, 2)
        nz, sc = cfg.noise, cfg.obs_scales
        self._noise_levels = np.concatenate([np.full(12, nz.dof_pos * sc.dof_pos), np.full(12, nz.dof_vel * sc.dof_vel),
                                             np.full(3, nz.gravity)])
        self.default_q = self.scene.default_q
        self.actions = np.zeros((n, 12))
        self.actions_prev = np.zeros((n, 12))
        self.q_des = np.tile(self.default_q, (n, 1))
        self.q_des_prev = self.q_des.copy()
        self.q_des_prev2 = self.q_des.copy()
        self.dq_prev = np.zeros((n, 12))
        self.tau = np.zeros((n, 12))  # mean applied torque of the last policy step
        self.episode_sums = np.zeros((n, len(ENV_TERMS)))
        self.foot_air_time = np.zeros((n, 4))  # s since each foot's last contact
        self.foot_radius = self.model.geom_size[idx.foot_geoms, 0].copy()  # (4,) m, the foot spheres
        self.foot_contact_prev = np.zeros((n, 4), dtype=bool)
        self._ep_len = np.zeros(n, dtype=np.int64)
        self.spawn_xy = np.zeros((n, 2))
        self.commanded_distance = np.zeros(n)
        self.nan_reset_total = 0
        self.curriculum_state = CurriculumState()  # iteration None: the end state (no assist, full ranges)
        self.assist_kp = self.assist_kd = 0.0
        self._track_term = REWARD_TERMS.index("tracking_lin_vel")
        self._track_sum = self._track_steps = 0.0  # tracking_lin_vel sums / steps of episodes ended this iteration
        self.last_terms: dict[str, np.ndarray] = {}
        self.extras: dict = {"log": {}}
        self._reset_envs(np.arange(n))
        self._obs = self._compute_observations()

    # ----------------------------------------------------------------------------------------- reset
    def _reset_envs(self, ids: np.ndarray) -> None:
        """Reset envs ``ids`` to a standing start with new randomization and commands."""
        if len(ids) == 0:
            return
        self.randomizer.draw(ids)
        self.sim.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        k = len(ids)
        origin = self.curriculum.origins(ids)
        xy = origin[:, :2] + (self.rng.uniform(-1.0, 1.0, (k, 2)) if self.curriculum.enabled else 0.0)
        yaw = self.rng.uniform(-np.pi, np.pi, k)
        qpos = np.tile(self.model.qpos0, (k, 1))
        qpos[:, :2] = xy
        ground = self.terrain.height_at(xy) if self.curriculum.enabled else np.zeros(k)
        qpos[:, 2] = np.maximum(ground, origin[:, 2]) + self.scene.stand_height + 0.02
        qpos[:, 3], qpos[:, 6] = np.cos(yaw / 2), np.sin(yaw / 2)
        q0 = self.default_q + self.rng.uniform(-0.1, 0.1, (k, 12))
        qpos[:, self.index.joint_qpos] = q0
        self.qpos[ids] = qpos
        self.qvel[ids] = 0.0
        self.sim.push("qpos", ids, qpos)
        self.sim.push("qvel", ids, np.zeros((k, self.model.nv)))
        self.sim.forward(ids)
        self.sim.pull("sensordata", self.sensordata)
        e0 = self.default_q - q0 + self.randomizer.motor_offset[ids]
        for s, local, sel in self.sim.split(ids):
            self.actuators[s].reset(local, e0[sel], np.zeros((len(sel), 12)))
        self.actions[ids] = 0.0
        self.actions_prev[ids] = 0.0
        self.q_des[ids] = self.default_q
        self.q_des_prev[ids] = self.default_q
        self.q_des_prev2[ids] = self.default_q
        self.dq_prev[ids] = 0.0
        self.tau[ids] = 0.0
        self.episode_sums[ids] = 0.0
        self.foot_air_time[ids] = 0.0
        self.foot_contact_prev[ids] = False
        self._ep_len[ids] = 0
        self.spawn_xy[ids] = xy
        self.commanded_distance[ids] = 0.0
        self.commands.reset(ids)

    def reset(self) -> tuple[TensorDict, dict]:
        """Reset every env."""
        self._reset_envs(np.arange(self.num_envs))
        self._obs = self._compute_observations()
        return self._obs, {}

    def reset_ids(self, ids) -> None:
        """Reset only envs ``ids`` (others are untouched)."""
        self._reset_envs(np.asarray(ids, dtype=np.int64))
        self._obs = self._compute_observations()

    # ------------------------------------------------------------------------------------------ step
    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        a = np.clip(actions.detach().cpu().numpy().astype(np.float64), -self.cfg.robot.clip_actions,
                    self.cfg.robot.clip_actions)
        self.actions_prev[:] = self.actions
        self.actions[:] = a
        self.q_des_prev2[:] = self.q_des_prev
        self.q_des_prev[:] = self.q_des
        self.q_des[:] = self.default_q + self.cfg.robot.action_scale * a
        self.dq_prev[:] = self.qvel[:, self._jd]
        self._target = self.q_des + self.randomizer.motor_offset
        self.tau[:] = 0.0
        for ev in self._net_done:
            ev.clear()
        self.sim.parallel(self._substeps)
        self.tau /= self.cfg.decimation
        self.sim.pull("qpos", self.qpos)
        self.sim.pull("qvel", self.qvel)
        self.sim.pull("sensordata", self.sensordata)
        return self._post_physics()

    def _substeps(self, k: int) -> None:
        """The decimation loop of shard k (runs on that shard's thread): actuator model + physics."""
        rows, batch, actuator = self.sim.slices[k], self.sim.batches[k], self.actuators[k]
        qpos, qvel, ctrl = self.sim.views("qpos")[k], self.sim.views("qvel")[k], self.sim.views("ctrl")[k]
        target, strength = self._target[rows], self.randomizer.motor_strength[rows]
        limit, tau_sum = self.index.torque_limit, self.tau[rows]
        kp_a, kd_a = self.assist_kp, self.assist_kd
        if k > 0:  # stagger: start after shard k-1's first actuator call, so nets overlap physics, not each other
            self._net_done[k - 1].wait()
        try:
            for i in range(self.cfg.decimation):
                e, dq = target - qpos[:, self._jq], qvel[:, self._jd]
                tau = strength * actuator.torque(e, dq)
                if kp_a or kd_a:  # stiffness warm start: tau += kp_a (q_des - q) - kd_a dq
                    tau += kp_a * e - kd_a * dq
                np.clip(tau, -limit, limit, out=tau)
                if i == 0:
                    self._net_done[k].set()
                ctrl[:] = tau
                tau_sum += tau
                batch.step()
        finally:
            self._net_done[k].set()  # an error here must not leave shard k+1 waiting forever

    def _post_physics(self) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        idx, sd = self.index, self.sensordata
        tau_applied = self.tau.copy()  # before resets zero it: the label of this step's transition
        finite = np.isfinite(self.qpos).all(1) & np.isfinite(self.qvel).all(1) & np.isfinite(sd).all(1)
        bad = ~finite | self.sim.unstable()  # NaN/inf left in the state, or MuJoCo's own reset of a bad state
        if bad.any():  # a physics blow-up: park the state so no NaN reaches the batch's numbers
            b = np.where(bad)[0]
            self.qpos[b] = self.model.qpos0
            self.qvel[b] = 0.0
            sd[b] = 0.0
            tau_applied[b] = 0.0
        self._ep_len += 1
        self.commanded_distance += np.linalg.norm(self.commands.commands[:, :2], axis=1) * self.dt
        self.commands.step()
        kin = self._kinematics()
        air_time, first_contact, self.foot_air_time = air_time_step(self.foot_air_time, kin["foot_contact"],
                                                                    self.foot_contact_prev, self.dt)
        self.foot_contact_prev = kin["foot_contact"].copy()
        state = StepState(
            lin_vel_b=kin["lin_vel_b"], ang_vel_b=kin["ang_vel_b"], projected_gravity=kin["g"],
            base_height=kin["base_height"], commands=self.commands.commands, q=kin["q"], dq=kin["dq"],
            dq_prev=self.dq_prev, tau=self.tau, actions=self.actions, actions_prev=self.actions_prev,
            q_des=self.q_des, q_des_prev=self.q_des_prev, q_des_prev2=self.q_des_prev2,
            foot_contact=kin["foot_contact"], foot_vel=kin["foot_vel"],
            collision_contacts=kin["collision_force"], soft_q_lower=self.soft_q_lower,
            soft_q_upper=self.soft_q_upper, dt=self.dt, foot_air_time=air_time, foot_first_contact=first_contact,
            foot_angvel=kin["foot_angvel"], foot_radius=self.foot_radius,
            foot_clearance=kin["foot_pos"][..., 2] - self.foot_radius - kin["foot_ground"])
        rc = self.cfg.rewards
        terms = compute_terms(state, rc.tracking_sigma, rc.tracking_ang_sigma, rc.base_height_target,
                              rc.contact_force_threshold, rc.lin_vel_form, rc.air_time_target,
                              rc.clearance_target)
        term_matrix = np.stack([terms[t] for t in ENV_TERMS], 1)  # (N, 16 + shaping)
        term_matrix[bad] = 0.0
        weighted = term_matrix * self._w_dt  # r_i * w_i * dt
        self.episode_sums += weighted  # logged with the full weights, whatever the curriculum scale
        scale = self.penalty_scale
        unclipped = (weighted * np.where(self._is_penalty, scale, 1.0)).sum(1) if scale < 1.0 else weighted.sum(1)
        reward = np.clip(unclipped, 0.0, None) if rc.clip_total_at_zero else unclipped
        self.last_terms = terms
        contact = np.linalg.norm(sd[:, idx.base_contact], axis=1) > rc.contact_force_threshold
        if self.cfg.terminate_on == "base_thighs":
            contact |= (np.linalg.norm(sd[:, idx.thigh_contact], axis=2) > rc.contact_force_threshold).any(1)
        flipped = kin["g"][:, 2] > 0.0
        time_out = self._ep_len >= self.max_episode_length
        terminated = (contact | flipped | bad) & ~time_out
        done = terminated | time_out | bad
        log = {NAN_RESETS: float(bad.sum())}
        if rc.clip_total_at_zero:
            log[CLIPPED_FRACTION] = float((unclipped < 0).mean())
        self.nan_reset_total += int(bad.sum())
        done_ids = np.where(done)[0]
        if len(done_ids):
            for j, term in enumerate(ENV_TERMS):
                if j < len(REWARD_TERMS) or self._w_dt[j] != 0:  # a shaping term is logged when it is on
                    log[episode_sum_key(term)] = torch.from_numpy(self.episode_sums[done_ids, j].copy())
            log[EPISODE_LENGTH] = torch.from_numpy(self._ep_len[done_ids] * self.dt)
            self._track_sum += float(self.episode_sums[done_ids, self._track_term].sum())
            self._track_steps += float(self._ep_len[done_ids].sum())
            for reason, mask in (("time_out", time_out), ("contact", contact & ~time_out & ~bad),
                                 ("flipped", flipped & ~contact & ~time_out & ~bad), ("nan", bad)):
                log[TERMINATIONS_PREFIX + reason] = float(mask[done_ids].mean())
            walked = np.linalg.norm(self.qpos[done_ids, :2] - self.spawn_xy[done_ids], axis=1)
            self.curriculum.update(done_ids, walked, self.commanded_distance[done_ids])
            self._reset_envs(done_ids)
            fresh = self._kinematics(done_ids)
            for key, value in fresh.items():
                kin[key][done_ids] = value
        log[TERRAIN_LEVEL] = float(self.curriculum.level.mean())
        log[PENALTY_SCALE] = scale
        log[ASSIST_KP], log[ASSIST_KD] = self.assist_kp, self.assist_kd
        log[DR_SCALE], log[COMMAND_SCALE] = self.randomizer.scale, self.commands.scale
        self._obs = self._compute_observations(kin, tau_applied)
        self.extras = {"time_outs": torch.from_numpy(time_out & ~bad), "log": log}
        if rc.clip_total_at_zero:  # lets the algorithm add its own terms (r_dyn) before the clip
            self.extras[UNCLIPPED_REWARD] = torch.from_numpy(unclipped.astype(np.float32))
        return (self._obs, torch.from_numpy(reward.astype(np.float32)), torch.from_numpy(done),
                self.extras)

    # ---------------------------------------------------------------------------------- observations
    def _kinematics(self, rows=slice(None)) -> dict[str, np.ndarray]:
        """Base, joint and foot quantities of envs ``rows`` (all by default), from state and sensors."""
        idx, sd, qpos, qvel = self.index, self.sensordata[rows], self.qpos[rows], self.qvel[rows]
        R = quat_to_rotmat(qpos[:, 3:7])
        lin_vel_b = (R * qvel[:, None, 0:3].transpose(0, 2, 1)).sum(1)  # R^T v_world
        g = -R[:, 2, :]  # R^T (0, 0, -1)
        foot_pos = sd[:, idx.foot_pos]  # (N, 4, 3)
        foot_ground = self.terrain.height_at(foot_pos[..., :2])  # (N, 4)
        foot_contact_data = sd[:, idx.foot_contact]  # (N, 4, 4): found, force xyz
        return {
            "lin_vel_b": lin_vel_b, "ang_vel_b": qvel[:, 3:6].copy(), "g": g,
            "base_height": qpos[:, 2] - foot_ground.mean(1),
            "q": qpos[:, self._jq].copy(), "dq": qvel[:, self._jd].copy(),
            "foot_pos": foot_pos, "foot_vel": sd[:, idx.foot_vel], "foot_angvel": sd[:, idx.foot_angvel],
            "foot_ground": foot_ground,
            "foot_contact": foot_contact_data[..., 0] > 0,
            "foot_force": -foot_contact_data[..., 1:4],  # ground reaction on the foot, world frame
            "collision_force": np.linalg.norm(sd[:, idx.collision_contact], axis=2),
        }

    def _compute_observations(self, kin: dict[str, np.ndarray] | None = None,
                              tau_applied: np.ndarray | None = None) -> TensorDict:
        """Fresh float32 arrays every step (rsl-rl keeps references to earlier observations)."""
        kin = self._kinematics() if kin is None else kin
        tau_applied = self.tau if tau_applied is None else tau_applied
        s, n, r = self.cfg.obs_scales, self.num_envs, self.randomizer
        P = obs_layout.PRIVILEGED_SLICES
        cmd = self.commands.commands
        critic = np.empty((n, obs_layout.NUM_CRITIC_OBS), dtype=np.float32)
        clean, priv = critic[:, :obs_layout.NUM_POLICY_OBS], critic[:, obs_layout.NUM_POLICY_OBS:]
        np.multiply(kin["q"] - self.default_q, s.dof_pos, out=clean[:, 0:12], casting="unsafe")
        np.multiply(kin["dq"], s.dof_vel, out=clean[:, 12:24], casting="unsafe")
        clean[:, 24:27] = kin["g"]
        clean[:, 27:39] = self.actions
        clean[:, 39:41] = cmd[:, :2] * s.lin_vel
        clean[:, 41] = cmd[:, 2] * s.ang_vel
        noisy = clean.copy()
        if self.cfg.noise.enabled:  # uniform in [-level, level] per dimension (observations.py)
            noisy[:, :27] += (self.rng.uniform(-1.0, 1.0, (n, 27)) * self._noise_levels).astype(np.float32)
        mg = self.index.mass * GRAVITY
        foot_z = kin["foot_pos"][:, :, 2]
        if self.terrain.heights is None:  # plane at z = 0: every grid sample has the foot's own height
            heights = np.broadcast_to(np.clip(foot_z, -1.0, 1.0)[:, :, None], (n, 4, 9))
        else:
            foot_xy = kin["foot_pos"][:, :, None, :2] + self._grid[None, None]  # (N, 4, 9, 2)
            heights = np.clip(foot_z[:, :, None] - self.terrain.height_at(foot_xy), -1.0, 1.0)
        priv[:, P["base_lin_vel"]] = kin["lin_vel_b"] * s.lin_vel
        priv[:, P["base_ang_vel"]] = kin["ang_vel_b"] * s.ang_vel
        priv[:, P["com_displacement"]] = r.com_displacement
        priv[:, P["foot_contact"]] = kin["foot_contact"]
        priv[:, P["foot_contact_force"]] = kin["foot_force"].reshape(n, 12) / mg
        priv[:, P["foot_contact_force_norm"]] = np.linalg.norm(kin["foot_force"], axis=2) / mg
        priv[:, P["friction"]] = r.friction[:, None]
        priv[:, P["restitution"]] = r.restitution[:, None]
        priv[:, P["foot_terrain_height"]] = heights.reshape(n, 36)
        priv[:, P["motor_strength"]] = r.motor_strength
        return TensorDict({"policy": torch.from_numpy(noisy), "privileged": torch.from_numpy(priv.copy()),
                           "critic": torch.from_numpy(critic),
                           "tau_applied": torch.from_numpy(tau_applied.astype(np.float32))}, batch_size=[n])

    # ------------------------------------------------------------------------------------ curricula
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

    def finish_curriculum(self) -> None:
        """Back to the end state (no assistance, full ranges and commands) and reset every env: how a
        trained policy is evaluated (the end-of-run gait summary)."""
        self.curriculum_state = CurriculumState()
        self._apply_curriculum()
        self.reset()

    def load_curriculum(self, state: dict) -> None:
        """Continue the curricula from a checkpoint's ``CurriculumState.to_dict()`` (``--resume``)."""
        self.curriculum_state = CurriculumState.from_dict(state)
        self._apply_curriculum()
        self.reset()  # every env drawn again under the restored ranges

    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Policy steps since each env's reset (a view: rsl-rl may randomize it to desync time-outs)."""
        return torch.from_numpy(self._ep_len)

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self._ep_len[:] = torch.as_tensor(value).cpu().numpy()

    def get_observations(self) -> TensorDict:
        return self._obs

    @property
    def num_obs(self) -> dict[str, int]:
        return {"policy": obs_layout.NUM_POLICY_OBS, "privileged": obs_layout.NUM_PRIVILEGED_OBS,
                "critic": obs_layout.NUM_CRITIC_OBS, "tau_applied": 12}
