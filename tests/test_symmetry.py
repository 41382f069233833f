"""The left-right mirror: involution, hand-derived entries, rsl-rl augmentation, and a mirrored state
stepping to the mirrored next state in the env."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest
import torch

from lab.config.presets import resolve
from lab.config.rsl import to_rsl_rl
from trainers.env import observations as L
from trainers.env import symmetry as S
from trainers.env.config import EnvConfig
from trainers.env.go2_env import GO2Env
from trainers.errors import UserInputError
from trainers.robot.model import default_robot_xml
from trainers.rsl_adapter import TensorDict

FL_HIP, FR_HIP, FL_THIGH, FR_THIGH, RL_CALF, RR_CALF = 0, 3, 1, 4, 8, 11


@pytest.mark.parametrize("mirror", [S.POLICY_MIRROR, S.PRIVILEGED_MIRROR, S.CRITIC_MIRROR, S.JOINT_MIRROR])
def test_mirror_is_an_involution(mirror):
    x = torch.randn(5, len(mirror))
    torch.testing.assert_close(mirror(mirror(x)), x, rtol=0, atol=0)
    assert not torch.equal(mirror(x), x)


def test_policy_mirror_entries_by_hand():
    o = np.zeros(L.NUM_POLICY_OBS)
    P = L.POLICY_SLICES
    o[P["dof_pos"].start + FL_HIP] = 0.3  # left hip abducted -> right hip adducted the same
    o[P["dof_pos"].start + FL_THIGH] = 0.7
    o[P["dof_vel"].start + RL_CALF] = -2.0
    o[P["projected_gravity"]] = (0.1, 0.2, -0.97)
    o[P["lin_vel_command"]] = (0.5, 0.25)
    o[P["ang_vel_command"]] = 0.4
    m = S.POLICY_MIRROR(o)
    assert m[P["dof_pos"].start + FR_HIP] == -0.3 and m[P["dof_pos"].start + FL_HIP] == 0.0
    assert m[P["dof_pos"].start + FR_THIGH] == 0.7
    assert m[P["dof_vel"].start + RR_CALF] == -2.0
    assert tuple(m[P["projected_gravity"]]) == (0.1, -0.2, -0.97)
    assert tuple(m[P["lin_vel_command"]]) == (0.5, -0.25)
    assert m[P["ang_vel_command"]][0] == -0.4


def test_privileged_mirror_entries_by_hand():
    s = np.zeros(L.NUM_PRIVILEGED_OBS)
    P = L.PRIVILEGED_SLICES
    s[P["base_lin_vel"]] = (0.6, 0.1, 0.0)
    s[P["base_ang_vel"]] = (1.0, 2.0, 3.0)  # axial: (-wx, wy, -wz)
    s[P["com_displacement"]] = (0.01, 0.02, 0.03)
    s[P["foot_contact"].start + 0] = 1.0  # FL touches -> FR touches
    s[P["foot_contact_force"].start + 3 * 2: P["foot_contact_force"].start + 3 * 3] = (0.1, 0.2, 0.9)  # RL
    grid = P["foot_terrain_height"].start
    s[grid + 0 * 9 + 0 * 3 + 0] = 0.05  # FL, sample (dx -0.1, dy -0.1) -> FR, sample (dx -0.1, dy +0.1)
    s[P["friction"]] = 1.7
    s[P["motor_strength"].start + FL_HIP] = 0.95  # a gain: swaps legs, keeps its sign
    m = S.PRIVILEGED_MIRROR(s)
    assert tuple(m[P["base_lin_vel"]]) == (0.6, -0.1, 0.0)
    assert tuple(m[P["base_ang_vel"]]) == (-1.0, 2.0, -3.0)
    assert tuple(m[P["com_displacement"]]) == (0.01, -0.02, 0.03)
    assert tuple(m[P["foot_contact"]]) == (0.0, 1.0, 0.0, 0.0)
    rr = P["foot_contact_force"].start + 3 * 3
    assert tuple(m[rr: rr + 3]) == (0.1, -0.2, 0.9)
    assert m[grid + 1 * 9 + 0 * 3 + 2] == 0.05 and m[grid] == 0.0
    assert m[P["friction"]][0] == 1.7
    assert m[P["motor_strength"].start + FR_HIP] == 0.95


def test_critic_mirror_is_policy_then_privileged():
    x = torch.randn(4, L.NUM_CRITIC_OBS)
    n = L.NUM_POLICY_OBS
    torch.testing.assert_close(S.CRITIC_MIRROR(x), torch.cat([S.POLICY_MIRROR(x[:, :n]), S.PRIVILEGED_MIRROR(x[:, n:])], 1))


def test_augmentation_doubles_the_batch_with_mirrors():
    obs = TensorDict({"policy": torch.randn(6, L.NUM_POLICY_OBS), "privileged": torch.randn(6, L.NUM_PRIVILEGED_OBS),
                      "critic": torch.randn(6, L.NUM_CRITIC_OBS), "tau_applied": torch.randn(6, 12)}, batch_size=[6])
    a = torch.randn(6, 12)
    aug_obs, aug_a = S.augment_with_mirror(env=None, obs=obs, actions=a)
    assert aug_obs.batch_size[0] == 12 and aug_a.shape == (12, 12)
    torch.testing.assert_close(aug_obs["tau_applied"][6:], S.JOINT_MIRROR(obs["tau_applied"]))
    torch.testing.assert_close(aug_obs["policy"][:6], obs["policy"])
    torch.testing.assert_close(aug_a[6:, FR_HIP], -a[:, FL_HIP])
    assert S.augment_with_mirror(obs=None, actions=a)[0] is None
    assert S.augment_with_mirror(obs=obs, actions=None)[1] is None


def test_the_option_reaches_rsl_rl_and_is_validated():
    cfg = resolve("with_aux", "smoke", 0, ["ppo.symmetry_augmentation=true"])
    sym = to_rsl_rl(cfg)["algorithm"]["symmetry_cfg"]
    assert sym["use_data_augmentation"] and sym["data_augmentation_func"] == "trainers.env.symmetry:augment_with_mirror"
    assert to_rsl_rl(resolve("with_aux", "smoke", 0))["algorithm"]["symmetry_cfg"] is None
    with pytest.raises(UserInputError, match="mirror-symmetric"):
        resolve("baseline", "smoke", 0, ["ppo.symmetry_augmentation=true", "env.terrain.foot_height_grid=-0.1,0,0.2"])


def _symmetric_base_xml(tmp_path) -> str:
    """go2.xml with the base inertia's off-diagonal xy and yz products zeroed (its principal axes are
    tilted ~1e-3 rad out of the sagittal plane; the rest of the model is mirror-symmetric)."""
    text = open(default_robot_xml()).read()
    line = re.search(r'<inertial pos="0.021112 0 -0.005366" quat="([^"]+)" mass="6.921" diaginertia="([^"]+)"/>', text)
    quat = np.array([float(v) for v in line.group(1).split()])
    diag = np.array([float(v) for v in line.group(2).split()])
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat / np.linalg.norm(quat))
    R = R.reshape(3, 3)
    inertia = R @ np.diag(diag) @ R.T
    full = (inertia[0, 0], inertia[1, 1], inertia[2, 2], 0.0, inertia[0, 2], 0.0)  # ixx iyy izz ixy ixz iyz
    new = line.group(0).replace(f'quat="{line.group(1)}"', "").replace(
        f'diaginertia="{line.group(2)}"', "fullinertia=\"" + " ".join(f"{v:.9g}" for v in full) + '"')
    path = tmp_path / "go2_symmetric.xml"
    path.write_text(text.replace(line.group(0), new))
    return str(path)


def _mirrored_pair_env(xml: str) -> GO2Env:
    """Two envs, env 1 the mirror of env 0 (state and commands); plain PD, no randomization, no noise."""
    cfg = EnvConfig(num_envs=2, seed=3, shards=1, nthread=1)
    cfg.robot.xml, cfg.robot.actuator = xml, "pd"
    cfg.randomization.enabled = cfg.noise.enabled = False
    env = GO2Env(cfg)
    idx = env.index
    qpos, qvel = env.qpos[[0]].numpy().copy(), env.qvel[[0]].numpy().copy()
    qvel[0, :6] = (0.4, 0.3, -0.1, 0.5, -0.3, 0.7)  # a moving, turning base, so every mirror sign matters
    qvel[0, idx.joint_dof] = np.linspace(-1.0, 1.0, 12)
    mq, mv = S.mirror_mujoco_state(qpos, qvel, idx.joint_qpos, idx.joint_dof)
    both_q, both_v = np.concatenate([qpos, mq]), np.concatenate([qvel, mv])
    env.sim.push("qpos", np.arange(2), torch.as_tensor(both_q))
    env.sim.push("qvel", np.arange(2), torch.as_tensor(both_v))
    env.sim.forward(np.arange(2))
    env.qpos[:], env.qvel[:] = torch.as_tensor(both_q), torch.as_tensor(both_v)
    env._pull("sensordata")
    env.commands.commands[0] = torch.tensor((0.5, 0.2, 0.6))
    env.commands.commands[1] = torch.tensor((0.5, -0.2, -0.6))
    env._obs = env._compute_observations()
    return env


def _mirror_error(env: GO2Env, obs) -> dict[str, float]:
    return {g: float((S.GROUP_MIRRORS[g](obs[g][0]) - obs[g][1]).abs().max()) for g in S.GROUP_MIRRORS}


def test_a_mirrored_state_steps_to_the_mirrored_next_state(tmp_path):
    env = _mirrored_pair_env(_symmetric_base_xml(tmp_path))
    assert max(_mirror_error(env, env._obs).values()) < 1e-9
    rng = np.random.default_rng(0)
    worst = {}
    for _ in range(15):  # 0.3 s: the feet land, slide and push with random targets
        a = torch.from_numpy(rng.uniform(-1.0, 1.0, 12)).float()
        obs, rew, done, _ = env.step(torch.stack([a, S.JOINT_MIRROR(a)]))
        assert not done.any()
        for g, err in _mirror_error(env, obs).items():
            worst[g] = max(worst.get(g, 0.0), err)
        assert abs(float(rew[0] - rew[1])) < 1e-6  # every reward term is mirror-invariant
    # measured: 0 in every group (MuJoCo computes the mirrored contacts exactly); with go2.xml's tilted base
    # inertia the same rollout drifts to 6e-5 (policy), 2.7e-4 (privileged), 9.6e-4 N m (torques)
    assert all(v < 1e-6 for v in worst.values()), worst
