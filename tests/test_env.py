"""The batched GO2 env: shapes, noise, randomization, determinism, per-env resets, NaN isolation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from trainers.env import observations as L
from trainers.env.config import EnvConfig
from trainers.env.go2_env import GO2Env, column_block_reader, quat_to_rotmat
from trainers.env.randomization import measure_restitution, restitution_to_dampratio
from trainers.env.rewards import PAPER_WEIGHTS
from trainers.names import NAN_RESETS, REWARD_TERMS, episode_sum_key
from trainers.robot import constants as C
from trainers.rsl_adapter import VecEnv


def make_env(n=8, **over) -> GO2Env:
    cfg = EnvConfig(num_envs=n, seed=over.pop("seed", 0))
    for key, value in over.items():
        section, name = key.split("__")
        setattr(getattr(cfg, section), name, value)
    return GO2Env(cfg)


@pytest.fixture(scope="module")
def env():
    return make_env(8)


def test_is_an_rsl_rl_vecenv_with_documented_groups(env):
    assert isinstance(env, VecEnv)
    obs = env.get_observations()
    assert obs["policy"].shape == (8, L.NUM_POLICY_OBS) == (8, 42)
    assert obs["privileged"].shape == (8, L.NUM_PRIVILEGED_OBS) == (8, 79)
    assert obs["critic"].shape == (8, 121)
    o, r, d, extras = env.step(torch.zeros(8, 12))
    assert r.shape == (8,) and d.shape == (8,) and extras["time_outs"].shape == (8,)
    assert env.max_episode_length == 1000  # 20 s at 50 Hz
    # the documented layout (observations.py docstring)
    assert L.PRIVILEGED_SLICES["foot_terrain_height"] == slice(31, 67)
    assert L.PRIVILEGED_SLICES["motor_strength"] == slice(67, 79)
    priv = obs["privileged"].numpy()
    np.testing.assert_allclose(priv[:, 67:79], env.randomizer.motor_strength, rtol=1e-6)
    np.testing.assert_allclose(priv[:, 29], env.randomizer.friction, rtol=1e-6)
    np.testing.assert_allclose(obs["policy"][:, 27:39].numpy(), 0.0)  # a_{t-1} after a zero action


def test_noise_within_the_table_bounds(env):
    env.step(torch.zeros(8, 12))
    obs = env.get_observations()
    clean, noisy = obs["critic"][:, :42], obs["policy"]
    diff = (noisy - clean).abs()
    s = env.cfg.obs_scales
    assert diff[:, 0:12].max() <= 0.01 * s.dof_pos + 1e-6
    assert diff[:, 12:24].max() <= 1.5 * s.dof_vel + 1e-6
    assert diff[:, 24:27].max() <= 0.05 + 1e-6
    assert diff[:, 27:].max() == 0.0  # actions and commands are exact
    assert diff[:, 12:24].max() > 0.5 * 1.5 * s.dof_vel  # noise is really there (uniform, 96 draws)


def test_projected_gravity_and_body_velocity_frames():
    yaw90 = np.array([[np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]])  # +90 deg about z
    R = quat_to_rotmat(torch.as_tensor(yaw90))[0].numpy()
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    pitch = np.array([[np.cos(0.25), 0, np.sin(0.25), 0]])  # 0.5 rad nose down about +y
    g = -quat_to_rotmat(torch.as_tensor(pitch))[0][2, :].numpy()  # R^T (0, 0, -1)
    np.testing.assert_allclose(g, [np.sin(0.5), 0, -np.cos(0.5)], atol=1e-12)


def test_randomization_draws_inside_ranges_and_reach_the_model():
    e = make_env(64)
    r, c = e.randomizer, e.cfg.randomization
    for name in ("motor_strength", "motor_offset", "friction", "restitution", "com_displacement"):
        lo, hi = getattr(c, name)
        v = getattr(r, name)
        assert v.min() >= lo and v.max() <= hi, name
        assert v.max() - v.min() > 0.5 * (hi - lo), name  # spread over the range, not one value
    k = 5
    model_k = e.sim.batches[0].get_model(k)
    foot = e.index.foot_geoms[0]
    # the default combine is PhysX's average with legged_gym's ground (mu 1, e 0)
    assert model_k.geom_friction[foot, 0] == pytest.approx((float(r.friction[k]) + 1.0) / 2)
    np.testing.assert_allclose(model_k.body_ipos[e.index.base_body],
                               e.model.body_ipos[e.index.base_body] + r.com_displacement[k].numpy())
    assert model_k.geom_solref[foot, 1] == pytest.approx(restitution_to_dampratio(float(r.restitution[k]) / 2, 0.005))


def test_a_com_reveal_ramps_the_privileged_com_in_after_a_spawn_and_leaves_the_critic_the_draw():
    """com_reveal_s 0.1 s at dt 0.02 s: the privileged group's COM is 0 at the spawn, k * 0.02 / 0.1 = k/5 of the
    draw after k steps, the draw from step 5 on; the critic and the physics have the draw throughout (a twin env of
    the same seed without the reveal gives the same critic observations, step for step)."""
    revealed, plain = make_env(4, randomization__com_reveal_s=0.1), make_env(4)
    com = L.PRIVILEGED_SLICES["com_displacement"]
    draw = plain.get_observations()["privileged"][:, com]
    assert draw.abs().max() > 0.02  # draws of +-0.15 m: a ramp to see
    for k in range(8):
        o, twin = revealed.get_observations(), plain.get_observations()
        torch.testing.assert_close(o["privileged"][:, com], draw * min(k / 5, 1.0), atol=1e-7, rtol=0)
        assert torch.equal(o["critic"], twin["critic"]), k
        assert torch.equal(o["privileged"][:, com.stop:], twin["privileged"][:, com.stop:]), k
        _, _, dones, _ = revealed.step(torch.zeros(4, 12))
        plain.step(torch.zeros(4, 12))
        assert not dones.any()  # 8 steps of the default pose: no robot respawns inside the ramp


def test_foot_material_combine_rules_reach_the_model():
    # a foot material of mu 0.05 and e 0.4 meets the ground: PhysX's average with mu 1, e 0 gives a contact
    # of mu 0.525 and e 0.2; "foot" keeps 0.05 / 0.4; an icy ground (mu 0.2, e 0.3) averages to 0.125 / 0.35
    for combine, ground, (mu, e) in (("average", (1.0, 0.0), (0.525, 0.2)), ("foot", (1.0, 0.0), (0.05, 0.4)),
                                     ("average", (0.2, 0.3), (0.125, 0.35))):
        env = make_env(2, randomization__friction=(0.05, 0.05), randomization__restitution=(0.4, 0.4),
                       randomization__material_combine=combine, randomization__ground_friction=ground[0],
                       randomization__ground_restitution=ground[1])
        np.testing.assert_allclose(env.randomizer.friction, 0.05)  # the draw: what the privileged vector reads
        m = env.sim.batches[0].get_model(0)
        foot = env.index.foot_geoms
        np.testing.assert_allclose(m.geom_friction[foot, 0], mu, err_msg=combine)
        np.testing.assert_allclose(m.geom_solref[foot, 1], restitution_to_dampratio(np.array(e), 0.005), err_msg=combine)


@pytest.mark.parametrize("damping, expected", [(0.0, 0.0), (0.7, 0.7), (None, C.JOINT_DAMPING)])
def test_joint_damping_setting_reaches_the_stepped_model(damping, expected):
    """Passive joint torque is -b dq: with dq = 1 rad/s on every joint, qfrc_passive = -b on each."""
    import mujoco

    e = make_env(2, robot__joint_damping=damping)
    m = e.sim.batches[-1].get_model(0)  # the last env, in the last shard
    d = mujoco.MjData(m)
    d.qpos[:] = e.qpos[-1]
    d.qvel[e.index.joint_dof] = 1.0
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qfrc_passive[e.index.joint_dof], -expected, atol=1e-12)


@pytest.mark.parametrize("e_target", [0.1, 0.25, 0.4])
def test_restitution_mapping_gives_the_bounce_it_promises(e_target):
    zeta = float(restitution_to_dampratio(np.array(e_target), 0.005))
    assert measure_restitution(zeta, 0.005) == pytest.approx(e_target, abs=0.03)


def _rollout(seed, steps=30, n=6):
    e = make_env(n, seed=seed)
    rng = np.random.default_rng(123)
    out = []
    for _ in range(steps):
        obs, rew, done, _ = e.step(torch.from_numpy(rng.normal(0, 0.5, (n, 12)).astype(np.float32)))
        out.append((e.qpos.numpy().copy(), obs["policy"].numpy().copy(), rew.numpy().copy()))
    return out


def test_same_seed_same_trajectory_other_seed_other():
    a, b, c = _rollout(1), _rollout(1), _rollout(2)
    for (qa, oa, ra), (qb, ob, rb) in zip(a, b):
        np.testing.assert_array_equal(qa, qb)
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
    assert not np.array_equal(a[-1][0], c[-1][0])


@pytest.mark.parametrize("actuator", ["pd", "net"])
def test_shard_count_does_not_change_trajectories(actuator):
    envs = []
    for shards in (1, 2):
        cfg = EnvConfig(num_envs=6, seed=3, shards=shards, nthread=2)
        cfg.robot.actuator = actuator
        envs.append(GO2Env(cfg))
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = torch.from_numpy(rng.normal(0, 0.5, (6, 12)).astype(np.float32))
        for e in envs:
            e.step(a)
    assert envs[1].sim.nshard == 2
    if actuator == "pd":  # physics alone: bit-identical
        np.testing.assert_array_equal(envs[0].qpos, envs[1].qpos)
    else:  # the net's float32 matmuls round differently for other batch shapes (~1e-7 relative)
        np.testing.assert_allclose(envs[0].qpos, envs[1].qpos, atol=1e-6)


def _quiet_env(n=6):
    return make_env(n, randomization__enabled=False, noise__enabled=False)


@pytest.mark.parametrize("shards", [1, 2])
def test_first_observation_sees_the_feet_where_they_are(shards):
    # the sensors after construction are those of mj_forward at the start state (a bug read them as zeros:
    # every foot at the world origin), so a second forward of the unchanged state changes nothing
    cfg = EnvConfig(num_envs=4, seed=0, shards=shards, nthread=2)
    cfg.terrain.kind = "flat"
    e = GO2Env(cfg)
    first = e.sensordata.numpy().copy()
    e.sim.forward()
    np.testing.assert_array_equal(e.sim.pull("sensordata", torch.empty_like(e.sensordata)).numpy(), first)
    # standing start: each foot centre one foot radius plus 0-8 cm above the flat ground (2 cm drop, q0 noise)
    foot_z = first[:, e.index.foot_pos][..., 2]
    assert (foot_z > e.foot_radius.numpy()).all() and (foot_z < 0.1).all()


def test_reset_touches_only_its_envs():
    e, ref = _quiet_env(), _quiet_env()
    z = torch.zeros(6, 12)
    for _ in range(10):
        e.step(z)
        ref.step(z)
    e.reset_ids([2, 4])
    assert e._ep_len[2] == 0 and e._ep_len[4] == 0 and e._ep_len[0] == 10
    others = [0, 1, 3, 5]
    np.testing.assert_array_equal(e.qpos[others], ref.qpos[others])
    for _ in range(5):
        e.step(z)
        ref.step(z)
    np.testing.assert_array_equal(e.qpos[others], ref.qpos[others])
    assert not np.allclose(e.qpos[2], ref.qpos[2])


def test_nan_state_resets_only_that_env():
    e, ref = _quiet_env(), _quiet_env()
    z = torch.zeros(6, 12)
    for _ in range(5):
        e.step(z)
        ref.step(z)
    k = next(i for i, rows in enumerate(e.sim.slices) if rows.start <= 3 < rows.stop)
    e.sim.views("qvel")[k][3 - e.sim.slices[k].start, 8] = np.nan  # a blow-up in env 3, in its shard
    obs, rew, done, extras = e.step(z)
    ref.step(z)
    assert done.tolist() == [False, False, False, True, False, False]
    assert extras["log"][NAN_RESETS] == 1.0 and e.nan_reset_total == 1
    assert not extras["time_outs"][3]
    assert torch.isfinite(rew).all() and all(torch.isfinite(v).all() for v in obs.values())
    assert e._ep_len[3] == 0
    others = [0, 1, 2, 4, 5]
    np.testing.assert_array_equal(e.qpos[others], ref.qpos[others])
    for _ in range(3):
        _, rew, done, _ = e.step(z)
    assert torch.isfinite(rew).all() and not done.any()


def test_a_non_finite_sensor_resets_its_env_even_where_inf_and_minus_inf_meet():
    # the finite check reads each row's sum: +inf and -inf in one row sum to NaN, which must still count
    e = _quiet_env()
    z = torch.zeros(6, 12)
    e.step(z)
    e.sim.parallel(e._substeps)
    for name in ("qpos", "qvel", "sensordata"):
        e._pull(name)
    e.sensordata[2, 5], e.sensordata[2, 7] = np.inf, -np.inf
    e.sensordata[4, 0] = -np.inf
    _, rew, done, extras = e._post_physics()
    assert done.tolist() == [False, False, True, False, True, False]
    assert extras["log"][NAN_RESETS] == 2.0
    assert torch.isfinite(rew).all()


def test_sensor_blocks_read_the_compiled_models_addresses_as_views():
    e = make_env(3)
    sd = e.sensordata
    for name, reader in e._sensor.items():
        block = reader(sd)
        np.testing.assert_array_equal(block, sd[:, torch.as_tensor(getattr(e.index, name))])
        assert block.untyped_storage().data_ptr() == sd.untyped_storage().data_ptr(), \
            f"{name} is a copy: the GO2 sensor layout is no longer regular"


def test_column_block_reader_views_regular_blocks_and_gathers_the_rest():
    x = torch.arange(40.0).reshape(2, 20)
    regular = np.array([[3, 4, 5], [9, 10, 11], [15, 16, 17]])  # 3 sensors of 3 values, 6 apart
    irregular = np.array([[3, 4, 5], [9, 10, 11], [14, 15, 16]])
    for idx in (regular, irregular, np.array([2, 3, 4]), np.array([2, 4, 5]), np.array([[7, 8, 9, 10]])):
        got = column_block_reader(idx, x.device)(x)
        np.testing.assert_array_equal(got, x[:, torch.as_tensor(idx)])
    view = column_block_reader(regular, x.device)(x)
    assert view.untyped_storage().data_ptr() == x.untyped_storage().data_ptr()  # a view, not a copy
    assert view[1, 2, 0] == 20 + 15
    gathered = column_block_reader(irregular, x.device)(x)
    assert gathered.untyped_storage().data_ptr() != x.untyped_storage().data_ptr()


def test_episode_sums_are_weighted_by_dt_and_reported_at_time_out():
    e = make_env(4, randomization__enabled=False, noise__enabled=False)
    e.max_episode_length = 25
    z = torch.zeros(4, 12)
    manual = np.zeros((4, len(REWARD_TERMS)))
    for step in range(25):
        _, rew, done, extras = e.step(z)
        if step < 24:
            manual += np.stack([e.last_terms[t] for t in REWARD_TERMS], 1) * [PAPER_WEIGHTS[t] * 0.02 for t in REWARD_TERMS]
    assert done.all() and extras["time_outs"].all()
    manual += np.stack([e.last_terms[t] for t in REWARD_TERMS], 1) * [PAPER_WEIGHTS[t] * 0.02 for t in REWARD_TERMS]
    for j, term in enumerate(REWARD_TERMS):
        np.testing.assert_allclose(extras["log"][episode_sum_key(term)].numpy(), manual[:, j], rtol=1e-9, err_msg=term)
    # standing still on a zero command: lin-vel tracking near its maximum of 1.0 * dt per step
    assert 0 < extras["log"][episode_sum_key("tracking_lin_vel")].mean() <= 25 * 0.02


def test_contact_termination_and_flip():
    e = _quiet_env(2)
    qpos = e.qpos.numpy().copy()
    qpos[1, 3:7] = [0, 1, 0, 0]  # upside down, 1 m up
    qpos[1, 2] = 1.0
    e.sim.push("qpos", np.array([1]), torch.as_tensor(qpos[1:2]))
    e.sim.forward(np.array([1]))
    _, _, done, extras = e.step(torch.zeros(2, 12))
    assert done.tolist() == [False, True] and not extras["time_outs"][1]
    assert extras["log"]["termination/flipped"] == 1.0


def test_torques_respect_limits_and_strength(env):
    env.step(torch.full((8, 12), 100.0))  # far targets: saturate
    assert (np.abs(env.tau.numpy()) <= env.index.torque_limit + 1e-9).all()
    assert np.abs(env.tau.numpy()).max() > 0.9 * env.index.torque_limit.min()


def test_episode_length_buffer_can_be_randomized_by_the_runner():
    e = make_env(4, randomization__enabled=False)
    e.max_episode_length = 30
    e.episode_length_buf = torch.tensor([0, 10, 28, 5])  # rsl-rl's init_at_random_ep_len
    _, _, done, extras = e.step(torch.zeros(4, 12))
    assert e.episode_length_buf.tolist()[:2] == [1, 11] and e.episode_length_buf[3] == 6
    _, _, done, extras = e.step(torch.zeros(4, 12))
    assert done.tolist() == [False, False, True, False] and extras["time_outs"][2]


def test_penalty_curriculum_scales_only_penalties_in_the_reward():
    cfg = EnvConfig(num_envs=4, seed=0)
    cfg.curriculum.penalty_scale_start, cfg.curriculum.penalty_iterations = 0.0, (0, 4)
    cfg.rewards.clip_total_at_zero = False
    cfg.randomization.enabled = False  # no falls: episode sums must not reset inside the check
    e = GO2Env(cfg)
    w = np.array([PAPER_WEIGHTS[t] * 0.02 for t in REWARD_TERMS])
    for step in range(1, 7):  # one step per "iteration" here: p = min(1, it / 4)
        e.begin_iteration(step)
        before = e.episode_sums.numpy().copy()
        _, rew, _, extras = e.step(torch.zeros(4, 12))
        terms = np.stack([e.last_terms[t] for t in REWARD_TERMS], 1) * w
        scale = min(1.0, step / 4)
        assert extras["log"]["curriculum/penalty_scale"] == pytest.approx(scale)
        expected = terms[:, w > 0].sum(1) + scale * terms[:, w < 0].sum(1)
        np.testing.assert_allclose(rew.numpy(), expected, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose((e.episode_sums.numpy() - before)[:, :16], terms, rtol=1e-9)  # logged with full weights


def test_an_error_in_one_shard_raises_instead_of_hanging_the_other():
    import threading

    env = GO2Env(EnvConfig(num_envs=4, seed=0, shards=2, nthread=2))
    env.reset()

    def broken(e, dq):
        raise RuntimeError("actuator failed")

    env.actuators[0].torque = broken  # shard 1 waits on shard 0's first actuator call
    errors = []

    def step():
        try:
            env.step(torch.zeros(4, 12))
        except RuntimeError as exc:
            errors.append(str(exc))

    t = threading.Thread(target=step, daemon=True)
    t.start()
    t.join(30)
    assert not t.is_alive(), "env.step hung"
    assert errors == ["actuator failed"]


def test_reference_plant_in_the_env_acts_on_the_reset_error_first():
    # plant (trainers/actuator/plant.py): latency, so the first substep's command is kp e0 - kd dq0 from the reset
    # (e0 = q_des - q0, dq0 = 0), which is also where the torque lag starts: tau = kp e0 + ripple N(0, 0.1 N m);
    # one substep per policy step makes env.tau that first torque (no randomization: strength 1, offset 0)
    cfg = EnvConfig(num_envs=4, seed=0, decimation=1)
    cfg.robot.actuator, cfg.randomization.enabled = "plant", False
    e = GO2Env(cfg)
    q0 = e.qpos[:, e.index.joint_qpos].numpy().copy()
    e.step(torch.zeros(4, 12))  # q_des = the default pose
    expected = C.PD_STIFFNESS * (e.default_q.numpy() - q0)
    ripple = e.tau.numpy() - expected
    assert np.abs(expected).max() > 1.0  # the start pose is off the default by up to 0.1 rad: up to 2 N m
    assert np.abs(ripple).max() < 0.5 and ripple.std() == pytest.approx(0.1, abs=0.03)  # 48 draws of N(0, 0.1)


def test_the_env_refuses_a_device_it_cannot_run_on():
    from trainers.errors import UserInputError

    with pytest.raises(UserInputError, match="env.backend=batch keeps the physics state on cpu.*env.warp.device=cuda"):
        GO2Env(EnvConfig(num_envs=2, seed=0), device="cuda")


def test_the_env_steps_on_after_a_rollout_under_inference_mode():
    # an eval rollout steps the env under torch.inference_mode(); the env's state must stay normal tensors,
    # or the next in-place update outside it (a reset, a training step) raises
    e = make_env(2, randomization__enabled=False)
    with torch.inference_mode():
        e.step(torch.zeros(2, 12))
    e.reset_ids([0])  # writes rows of the state the rollout's step left behind
    obs, _, _, _ = e.step(torch.zeros(2, 12))
    assert not e.qpos.is_inference() and not obs["policy"].is_inference()


def test_env_trajectory_finds_the_same_env_and_a_changed_one(tmp_path, capsys, benchmark_script):
    et = benchmark_script("env_trajectory")
    a, b = et.record("standing", steps=10), et.record("standing", steps=10)
    assert a["qpos"].shape == (10, 8, 19) and a["terms"].shape[2] == len(et.ENV_TERMS)
    assert et.compare(a, b)[1]  # one seed, one env: bit for bit
    b["qpos"][7, 3, 0] += 1e-6  # one coordinate of one robot at step 7
    lines, same = et.compare(a, b)
    qpos_line = lines[list(a).index("qpos")]
    assert not same and "max |diff| 1.000e-06" in qpos_line and "first step over 1e-9: 7" in qpos_line
    np.savez(tmp_path / "a.npz", **a)
    assert et.main(["compare", str(tmp_path / "a.npz"), str(tmp_path / "missing.npz")]) == 2
    assert "cannot read a recording" in capsys.readouterr().err
