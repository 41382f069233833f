"""Curricula: schedule values at given iterations (worked by hand), and their effect on the env."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lab.config.presets import resolve
from trainers.env import curriculum as K
from trainers.env.config import CurriculumConfig, EnvConfig
from trainers.env.go2_env import GO2Env
from trainers.errors import UserInputError


def test_linear_ramp_by_hand():
    # 20 up to iteration 70, linear to 0 at 130: 20 * (1 - (100 - 70) / 60) = 10 at 100, 20 * 50/60 at 80
    values = [K.linear_ramp(i, (70, 130), 20.0, 0.0) for i in (0, 70, 80, 100, 129, 130, 500)]
    assert values == pytest.approx([20.0, 20.0, 20 * 50 / 60, 10.0, 20 / 60, 0.0, 0.0])
    # an empty window (b, b): start before b, end from b on; (0, 0) is the end value throughout
    assert [K.linear_ramp(i, (5, 5), 1.0, 3.0) for i in (4, 5, 6)] == [1.0, 3.0, 3.0]
    assert K.linear_ramp(0, (0, 0), 1.0, 3.0) == 3.0


def test_assist_gains_and_dr_scale_by_hand():
    c = CurriculumConfig(assist_kp=20.0, assist_kd=0.5, assist_iterations=(50, 110),
                         dr_scale_start=0.2, dr_iterations=(110, 210))
    assert K.assist_gains(c, 0) == (20.0, 0.5)
    assert K.assist_gains(c, 80) == pytest.approx((10.0, 0.25))  # half-way through 50-110
    assert K.assist_gains(c, 110) == (0.0, 0.0) and K.assist_gains(c, 1000) == (0.0, 0.0)
    assert K.dr_scale(c, 100) == 0.2
    assert K.dr_scale(c, 160) == pytest.approx(0.2 + 0.8 * 0.5)  # 0.6
    assert K.dr_scale(c, 210) == 1.0
    assert K.dr_scale(CurriculumConfig(), 0) == 1.0  # default: the full ranges from the start


def test_scaled_range_shrinks_about_the_nominal_value():
    assert K.scaled_range((0.05, 4.5), 0.8, 0.0) == (0.8, 0.8)
    lo, hi = K.scaled_range((0.05, 4.5), 0.8, 0.5)
    assert (lo, hi) == pytest.approx((0.425, 2.65))  # 0.8 - 0.375, 0.8 + 1.85
    assert K.scaled_range((-0.15, 0.15), 0.0, 1.0) == (-0.15, 0.15)


def test_command_scale_grows_only_on_good_iterations():
    c = CurriculumConfig(command_scale_start=0.3, command_scale_step=0.25, command_threshold=0.7)
    assert K.next_command_scale(c, 0.3, 0.69) == 0.3
    assert K.next_command_scale(c, 0.3, None) == 0.3  # no episode ended: no evidence
    assert K.next_command_scale(c, 0.3, 0.7) == pytest.approx(0.55)
    assert K.next_command_scale(c, 0.9, 0.95) == 1.0  # capped at the full ranges


def _env(n=6, **curriculum) -> GO2Env:
    cfg = EnvConfig(num_envs=n, seed=0)
    cfg.noise.enabled = False
    for key, value in curriculum.items():
        setattr(cfg.curriculum, key, value)
    return GO2Env(cfg)


def test_an_env_never_told_an_iteration_runs_the_end_state():
    e = _env(assist_kp=20.0, assist_kd=0.5, assist_iterations=(0, 10), dr_scale_start=0.0, dr_iterations=(0, 10),
             command_scale_start=0.1)
    assert (e.assist_kp, e.assist_kd, e.randomizer.scale, e.commands.scale) == (0.0, 0.0, 1.0, 1.0)
    e.begin_iteration(5)
    assert (e.assist_kp, e.assist_kd) == pytest.approx((10.0, 0.25))
    assert e.randomizer.scale == pytest.approx(0.5) and e.commands.scale == pytest.approx(0.1)
    e.finish_curriculum()
    assert (e.assist_kp, e.randomizer.scale, e.commands.scale) == (0.0, 1.0, 1.0)


def test_randomization_at_scale_zero_is_nominal_and_at_half_within_half_the_ranges():
    e = _env(12, dr_scale_start=0.0, dr_iterations=(10, 20))
    e.begin_iteration(0)  # first call: every env reset and drawn at scale 0
    r = e.randomizer
    np.testing.assert_array_equal(r.com_displacement, 0.0)
    np.testing.assert_array_equal(r.motor_strength, 1.0)
    np.testing.assert_array_equal(r.friction, 0.8)  # the MJCF's foot friction
    e.begin_iteration(15)
    e.reset_ids(np.arange(12))
    assert r.com_displacement.abs().max() <= 0.075 and r.com_displacement.abs().max() > 0.03
    assert r.friction.min() >= 0.8 - 0.375 and r.friction.max() <= 0.8 + 1.85
    assert (r.motor_strength - 1.0).abs().max() <= 0.05


def test_assistive_pd_adds_exactly_kp_a_e_minus_kd_a_dq():
    """A kp 20 / kd 0.5 PD actuator plus a kp_a 20 / kd_a 0.5 assist applies the torques of a kp 40 / kd 1 PD:
    the same trajectory to rounding."""
    envs = []
    for kp, kd, assist in ((20.0, 0.5, (20.0, 0.5)), (40.0, 1.0, (0.0, 0.0))):
        cfg = EnvConfig(num_envs=4, seed=1)
        cfg.randomization.enabled = cfg.noise.enabled = False
        cfg.robot.actuator, cfg.robot.kp, cfg.robot.kd = "pd", kp, kd
        cfg.curriculum.assist_kp, cfg.curriculum.assist_kd = assist
        cfg.curriculum.assist_iterations = (100, 200)
        e = GO2Env(cfg)
        e.begin_iteration(0)
        envs.append(e)
    rng = np.random.default_rng(0)
    for _ in range(25):
        a = torch.from_numpy(rng.normal(0, 0.5, (4, 12)).astype(np.float32))
        for e in envs:
            e.step(a)
    assert envs[0].assist_kp == 20.0
    np.testing.assert_allclose(envs[0].tau, envs[1].tau, atol=1e-9)
    np.testing.assert_allclose(envs[0].qpos, envs[1].qpos, atol=1e-9)


def test_command_ranges_scale_and_standing_share():
    cfg = EnvConfig(num_envs=4000, seed=0)
    cfg.commands.small_to_zero = 0.0
    cfg.commands.standing_fraction = 0.25
    cfg.curriculum.command_scale_start = 0.5
    from trainers.env.commands import CommandGenerator

    gen = CommandGenerator(cfg.commands, 4000, 0.02, np.random.default_rng(0))
    gen.scale = 0.5
    gen.reset(np.arange(4000))
    cmd = gen.commands.numpy()
    standing = (cmd == 0).all(1)
    assert abs(standing.mean() - 0.25) < 0.03  # 4000 draws: 3 sigma ~ 0.02
    assert np.abs(cmd[:, 0]).max() <= 0.5 and np.abs(cmd[:, 0]).max() > 0.45  # vx in +-1 x 0.5


def test_thigh_contact_ends_an_episode_only_under_base_thighs():
    outcomes = {}
    for mode in ("base_thighs", "base"):
        cfg = EnvConfig(num_envs=1, seed=0, terminate_on=mode)
        cfg.randomization.enabled = cfg.noise.enabled = False
        e = GO2Env(cfg)
        idx = e.index
        pull = e.sim.pull

        def pull_with_thigh_contact(name, out):  # the first thigh's contact sensor reads (10, 10, 10) N
            pull(name, out)
            if name == "sensordata":
                out[0, idx.thigh_contact[0]] = 10.0

        e.sim.pull = pull_with_thigh_contact
        _, _, done, extras = e.step(torch.zeros(1, 12))
        outcomes[mode] = bool(done[0])
    assert outcomes == {"base_thighs": True, "base": False}


@pytest.mark.parametrize("key, value, needle", [
    ("env.curriculum.assist_kp", "-1", "assist_kp"),
    ("env.curriculum.assist_iterations", "[130,70]", "assist_iterations"),
    ("env.curriculum.dr_scale_start", "1.5", "dr_scale_start"),
    ("env.curriculum.command_threshold", "2", "command_threshold"),
    ("env.rewards.lin_vel_form", "one_sided", "lin_vel_form"),
    ("env.rewards.tracking_lateral_sigma", "0.1", "two-sided"),  # smoke keeps the paper's saturating form
    ("env.terminate_on", "thighs", "terminate_on"),
    ("env.commands.standing_fraction", "1.2", "standing_fraction"),
    ("idh.reward_reduce", "max", "reward_reduce"),
])
def test_bad_curriculum_and_reward_keys_are_one_line(key, value, needle):
    with pytest.raises(UserInputError, match=needle):
        resolve("with_aux", "smoke", 0, [f"{key}={value}"])


def test_lateral_sigma_must_be_positive():
    with pytest.raises(UserInputError, match="tracking_lateral_sigma must be > 0"):
        resolve("baseline", "cpu", 0, ["env.rewards.tracking_lateral_sigma=0"])
    assert resolve("baseline", "cpu", 0).env.rewards.tracking_lateral_sigma == 0.1  # v15
    assert resolve("baseline", "cpu", 0, ["env.rewards.tracking_lateral_sigma=none"]).env.rewards.tracking_lateral_sigma is None
    assert resolve("baseline", "cpu_plain", 0).env.rewards.tracking_lateral_sigma is None


def test_cpu_profile_ends_at_the_papers_actuator_and_ranges():
    cfg = resolve("baseline", "cpu", 0)
    c = cfg.env.curriculum
    last = cfg.run.iterations - 1
    assert K.assist_gains(c, last) == (0.0, 0.0) and K.dr_scale(c, last) == 1.0
    assert cfg.env.robot.actuator == "net" and cfg.env.randomization.com_displacement == (-0.15, 0.15)
    plain = resolve("baseline", "cpu_plain", 0).env.curriculum
    assert plain == CurriculumConfig()



def test_last_ramp_iteration_counts_only_the_curricula_in_use():
    assert K.last_ramp_iteration(CurriculumConfig()) == 0
    c = CurriculumConfig(assist_kp=20.0, assist_iterations=(70, 130), dr_scale_start=0.0, dr_iterations=(130, 230),
                         penalty_iterations=(0, 400))  # penalty_scale_start 1: that ramp is not in use
    assert K.last_ramp_iteration(c) == 230
