"""The ID head, dynamics reward and loss, and the PPO subclass, on fixed tensors and a tiny env."""

from __future__ import annotations

import contextlib
import io

import pytest
import torch

from lab.config.presets import resolve
from lab.config.rsl import to_rsl_rl
from trainers.env.go2_env import GO2Env
from trainers.errors import UserInputError
from trainers.ppo.dynamics import (
    AddLossGradient,
    check_coefficients,
    dynamics_loss,
    dynamics_reward,
)
from trainers.names import REWARD_TERMS
from trainers.ppo.runner import IDHRunner


def test_dynamics_reward_and_loss_by_hand():
    tau_a = torch.tensor([[1.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    tau_p = torch.tensor([[0.0, 0.0, 0.0], [3.0, 0.0, 4.0]])
    # ||.||^2 = 5 and 25; r = w dt ||.||^2 with w = -1e-2, dt = 0.02
    torch.testing.assert_close(dynamics_reward(tau_a, tau_p, -1e-2, 0.02), torch.tensor([-1e-3, -5e-3]))
    # the mean over the 3 joints: 5/3 and 25/3; without dt (the paper's formula as written): x 50
    torch.testing.assert_close(dynamics_reward(tau_a, tau_p, -1e-2, 0.02, "mean"), torch.tensor([-1e-3, -5e-3]) / 3)
    torch.testing.assert_close(dynamics_reward(tau_a, tau_p, -1e-2, 1.0), torch.tensor([-5e-2, -25e-2]))
    loss, metrics = dynamics_loss(tau_a, tau_p, 3e-4)
    assert loss.item() == pytest.approx(3e-4 * 15.0)
    assert metrics["torque_prediction_error"] == pytest.approx(15.0)


def test_coefficient_signs():
    check_coefficients(0.0, 0.0)
    check_coefficients(3e-4, -1e-2)
    with pytest.raises(UserInputError, match="alpha_dyn must be >= 0"):
        check_coefficients(-1e-4, -1e-2)
    with pytest.raises(UserInputError, match="w_dyn must be <= 0"):
        check_coefficients(1e-4, 1e-2)


def test_injected_gradient_equals_the_gradient_of_the_summed_loss():
    torch.manual_seed(0)
    trunk = torch.nn.Linear(5, 7)
    x = torch.randn(6, 5)
    tau_a = torch.randn(6, 3)
    alpha = 0.37

    def ppo_like(actions):
        return (actions ** 3).sum()

    out = trunk(x)
    explicit = ppo_like(out[:, :4]) + alpha * ((out[:, 4:] - tau_a) ** 2).sum(-1).mean()
    g_explicit = torch.autograd.grad(explicit, list(trunk.parameters()))
    out = trunk(x)
    actions = AddLossGradient.apply(out[:, :4], out[:, 4:], tau_a, alpha)
    g_injected = torch.autograd.grad(ppo_like(actions), list(trunk.parameters()))
    for a, b in zip(g_explicit, g_injected):
        torch.testing.assert_close(a, b)


def _runner(config, overrides=()):
    cfg = resolve(config, "smoke", 0, overrides)
    env = GO2Env(cfg.env)
    with contextlib.redirect_stdout(io.StringIO()):
        return IDHRunner(env, to_rsl_rl(cfg), log_dir=None), cfg


def _head_rows(runner):
    last = runner.alg.get_policy().mlp[-1]
    n = runner.alg.get_policy().num_action_params
    return last.weight[n:].detach().clone(), last.weight[:n].detach().clone(), last.bias[n:].detach().clone()


def test_baseline_has_no_head_outputs():
    runner, _ = _runner("baseline")
    actor = runner.alg.get_policy()
    assert actor.num_torques == 0 and actor.mlp[-1].out_features == 12
    assert [m.out_features for m in actor.mlp if isinstance(m, torch.nn.Linear)] == [512, 256, 128, 12]
    assert [m.out_features for m in actor.encoder if isinstance(m, torch.nn.Linear)] == [256, 128, 16]
    runner2, _ = _runner("with_aux")
    assert runner2.alg.get_policy().mlp[-1].out_features == 24


@pytest.mark.parametrize("config, head_moves", [("no_aux", False), ("with_aux", True)])
def test_alpha_zero_leaves_the_head_untouched_while_ppo_trains_the_trunk(config, head_moves):
    runner, _ = _runner(config)
    head_w, action_w, head_b = _head_rows(runner)
    trunk_w = runner.alg.get_policy().mlp[0].weight.detach().clone()
    with contextlib.redirect_stdout(io.StringIO()):
        runner.learn(2)
    new_head_w, new_action_w, new_head_b = _head_rows(runner)
    assert not torch.equal(trunk_w, runner.alg.get_policy().mlp[0].weight)
    assert not torch.equal(action_w, new_action_w)
    assert torch.equal(head_w, new_head_w) != head_moves
    assert torch.equal(head_b, new_head_b) != head_moves


@pytest.mark.parametrize("inside", [True, False])
def test_dynamics_reward_is_added_and_logged_per_episode(inside):
    runner, cfg = _runner("with_aux", [f"idh.reward_inside_clip={inside}", "idh.reward_reduce=sum"])
    alg, env = runner.alg, runner.env
    obs = env.get_observations()
    with torch.inference_mode():
        alg.act(obs)
        tau_p = alg._tau_pred.clone()
        obs2, rew, dones, extras = env.step(alg.transition.actions)
        env_reward = rew.clone()
        alg.process_env_step(obs2, rew, dones, extras)
    r_dyn = cfg.idh.w_dyn * env.dt * ((obs2["tau_applied"] - tau_p) ** 2).sum(-1)
    assert (env_reward >= 0).all() and (r_dyn < 0).all()
    if inside:  # r_dyn joins the env's terms before its clip at zero: r = max(0, sum of weighted terms + r_dyn)
        total = extras["reward_before_clip"] + r_dyn
        torch.testing.assert_close(rew, torch.clamp(total, min=0.0))
        assert extras["log"]["reward/clipped_fraction"] == pytest.approx(float((total < 0).float().mean()))
    else:  # after it: r = max(0, sum of weighted terms) + r_dyn; the clipped share is the env's own
        torch.testing.assert_close(rew, env_reward + r_dyn)
        unclipped = extras["reward_before_clip"]
        assert extras["log"]["reward/clipped_fraction"] == pytest.approx(float((unclipped < 0).float().mean()))
    stored = alg.storage.observations["tau_applied"][0]
    torch.testing.assert_close(stored, obs2["tau_applied"])  # the label is the torque of that transition


def test_dynamics_reward_share_of_an_ended_episode():
    """share = |r_dyn episode sum| / (sum over terms of |episode sum| + |r_dyn sum|), for the episodes that end."""
    runner, cfg = _runner("with_aux")
    alg, env = runner.alg, runner.env
    obs = env.get_observations()
    env.episode_length_buf = torch.full((env.num_envs,), env.max_episode_length - 2)  # time-outs in 2 steps
    shares = None
    with torch.inference_mode():
        for _ in range(2):
            actions = alg.act(obs)
            obs, rew, dones, extras = env.step(actions)
            alg.process_env_step(obs, rew, dones, extras)
        log = extras["log"]
        dyn = log["episode_sum/dynamics"]
        terms = torch.stack([log[f"episode_sum/{t}"].float().abs() for t in REWARD_TERMS]).sum(0)
        shares = log["dynamics/reward_share"]
    assert bool(dones.all()) and shares.shape == (env.num_envs,)
    torch.testing.assert_close(shares.double(), (dyn.abs() / (terms + dyn.abs())).double(), rtol=1e-5, atol=1e-7)
    assert ((shares > 0) & (shares < 1)).all()


@pytest.mark.parametrize("normalize", [False, True])
def test_exported_policy_has_12_outputs_and_no_torque_rows(tmp_path, normalize):
    runner, _ = _runner("with_aux", [f"policy.obs_normalization={normalize}"])
    actor = runner.alg.get_policy()
    if normalize:  # statistics of a shifted, scaled batch: the export must apply them too
        from tensordict import TensorDict

        batch = TensorDict({"policy": 3 + 2 * torch.randn(64, 42), "privileged": 5 + 4 * torch.randn(64, 79),
                            "critic": torch.randn(64, 121)}, batch_size=[64])
        actor.update_normalization(batch)
        assert actor.privileged_normalizer.mean.mean().item() == pytest.approx(5.0, abs=0.5)
        assert actor.obs_normalizer.std.mean().item() == pytest.approx(2.0, abs=0.3)
    with contextlib.redirect_stdout(io.StringIO()):
        runner.export_policy_to_jit(str(tmp_path))
        runner.export_policy_to_onnx(str(tmp_path))
    jit = torch.jit.load(str(tmp_path / "policy.pt"))
    x = torch.randn(3, 42 + 79)
    assert jit(x).shape == (3, 12)
    with torch.no_grad():
        from tensordict import TensorDict

        full = actor.mlp(actor.get_latent(TensorDict({"policy": x[:, :42], "privileged": x[:, 42:]}, batch_size=[3])))
    torch.testing.assert_close(jit(x), full[:, :12])
    import onnx

    model = onnx.load(str(tmp_path / "policy.onnx"))
    (out,) = model.graph.output
    assert [d.dim_value for d in out.type.tensor_type.shape.dim][-1] == 12
    import onnxruntime

    sess = onnxruntime.InferenceSession(str(tmp_path / "policy.onnx"))  # exported for batch 1
    got = torch.cat([torch.from_numpy(sess.run(None, {"obs": x[i:i + 1].numpy()})[0]) for i in range(3)]).numpy()
    torch.testing.assert_close(torch.from_numpy(got), full[:, :12], atol=1e-5, rtol=1e-5)
