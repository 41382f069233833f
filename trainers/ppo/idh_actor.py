"""Teacher actor with the Intrinsic Dynamics head (the paper's architecture table).

x_t = [o_t, l_t] with l_t = mu(s_hat_t), mu an MLP 256-128 ELU -> n_l on the privileged group; the policy
MLP 512-256-128 ELU ends in one Linear layer with n_a + n_tau rows: the first n_a feed the Gaussian
action distribution, the last n_tau (12 with the ID head, 0 for the baseline) are the torque
prediction tau_p [N m]. The head shares every hidden layer with the policy.

With ``obs_normalization`` the policy observations and the privileged vector (friction up to 4.5, contact
forces in body weights) each pass an empirical mean/std normalizer (rsl-rl's, updated after every PPO
update); exports and the student carry both.

Exports (TorchScript/ONNX through rsl-rl's exporters) contain the encoder, the trunk and the action rows
only: the last layer is cut to n_a rows, so an exported graph has no torque output.
"""

from __future__ import annotations

import copy

import torch
import torch.nn as nn

from trainers.ppo.dynamics import AddLossGradient, dynamics_loss
from trainers.rsl_adapter import MLP, EmpiricalNormalization, MLPModel, TensorDict

TORQUE_LABEL_GROUP = "tau_applied"  # observation group carrying tau_a; a training label, never an input


class IDHActor(MLPModel):
    def __init__(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str, output_dim: int,
                 hidden_dims=(512, 256, 128), activation: str = "elu", obs_normalization: bool = False,
                 distribution_cfg: dict | None = None, privileged_group: str = "privileged",
                 encoder_dims=(256, 128), latent_dim: int = 16, num_torques: int = 0) -> None:
        groups = obs_groups[obs_set]
        if privileged_group not in groups:
            raise ValueError(f"IDHActor needs the '{privileged_group}' group in obs_groups['{obs_set}'], got {groups}")
        # the MLPModel machinery sees only the policy groups; the privileged group goes through the encoder
        policy_groups = {**obs_groups, obs_set: [g for g in groups if g != privileged_group]}
        self._latent_dim = latent_dim
        super().__init__(obs, policy_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization,
                         distribution_cfg)
        self.privileged_group = privileged_group
        self.num_torques = num_torques
        self.num_action_params = self.distribution.input_dim if self.distribution is not None else output_dim
        n_priv = obs[privileged_group].shape[-1]
        self.privileged_normalizer = EmpiricalNormalization(n_priv) if obs_normalization else nn.Identity()
        self.encoder = MLP(n_priv, latent_dim, encoder_dims, activation)
        self.mlp = MLP(self.obs_dim + latent_dim, self.num_action_params + num_torques, hidden_dims, activation)
        if self.distribution is not None:
            self.distribution.init_mlp_weights(self.mlp)
        self.dynamics_loss_coef = 0.0  # set by the algorithm; > 0 adds L_dyn's gradient during updates
        self.torque_prediction: torch.Tensor | None = None
        self.dynamics_stats: list[dict[str, float]] = []

    def _get_latent_dim(self) -> int:
        return self.obs_dim + self._latent_dim

    def encode(self, privileged: torch.Tensor) -> torch.Tensor:
        """l_t = mu(normalized s_hat_t), (N, n_l)."""
        return self.encoder(self.privileged_normalizer(privileged))

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        """x_t = [normalized policy observations, mu(s_hat_t)]."""
        policy = self.obs_normalizer(torch.cat([obs[g] for g in self.obs_groups], dim=-1))
        return torch.cat([policy, self.encode(obs[self.privileged_group])], dim=-1)

    def update_normalization(self, obs: TensorDict) -> None:
        """Policy-observation statistics (rsl-rl's) and the privileged vector's."""
        super().update_normalization(obs)
        if self.obs_normalization:
            self.privileged_normalizer.update(obs[self.privileged_group])

    def forward(self, obs: TensorDict, masks=None, hidden_state=None, stochastic_output: bool = False) -> torch.Tensor:
        out = self.mlp(self.get_latent(obs))
        action_params, tau_p = out[..., :self.num_action_params], out[..., self.num_action_params:]
        self.torque_prediction = tau_p if self.num_torques else None
        if self.num_torques and torch.is_grad_enabled() and TORQUE_LABEL_GROUP in obs.keys():
            tau_a = obs[TORQUE_LABEL_GROUP]
            _, stats = dynamics_loss(tau_a, tau_p.detach(), self.dynamics_loss_coef)
            self.dynamics_stats.append(stats)
            if self.dynamics_loss_coef > 0:
                action_params = AddLossGradient.apply(action_params, tau_p, tau_a, self.dynamics_loss_coef)
        if self.distribution is not None:
            if stochastic_output:
                self.distribution.update(action_params)
                return self.distribution.sample()
            return self.distribution.deterministic_output(action_params)
        return action_params

    def as_jit(self) -> nn.Module:
        return ExportedTeacher(self)

    def as_onnx(self, verbose: bool = False) -> nn.Module:
        return ExportedTeacher(self)


def action_rows(mlp: nn.Sequential, n: int) -> nn.Sequential:
    """A copy of the policy trunk ``mlp`` whose last layer keeps only its first ``n`` rows (the action
    parameters; the ID head's torque rows are cut away)."""
    out = copy.deepcopy(mlp)
    last = out[len(out) - 1]
    trimmed = nn.Linear(last.in_features, n)
    with torch.no_grad():
        trimmed.weight.copy_(last.weight[:n])
        trimmed.bias.copy_(last.bias[:n])
    out[len(out) - 1] = trimmed
    return out


class ExportedTeacher(nn.Module):
    """Deterministic actions from [policy observations, privileged observations]; no torque output."""

    is_recurrent = False

    def __init__(self, actor: IDHActor):
        super().__init__()
        self.obs_normalizer = copy.deepcopy(actor.obs_normalizer)
        self.privileged_normalizer = copy.deepcopy(actor.privileged_normalizer)
        self.encoder = copy.deepcopy(actor.encoder)
        self.mlp = action_rows(actor.mlp, actor.num_action_params)
        self.deterministic_output = (actor.distribution.as_deterministic_output_module()
                                     if actor.distribution is not None else nn.Identity())
        self.num_policy_obs = actor.obs_dim
        self.input_size = actor.obs_dim + actor.encoder[0].in_features

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        policy = self.obs_normalizer(x[:, :self.num_policy_obs])
        latent = self.encoder(self.privileged_normalizer(x[:, self.num_policy_obs:]))
        return self.deterministic_output(self.mlp(torch.cat([policy, latent], dim=-1)))

    @torch.jit.export
    def reset(self) -> None:
        """No recurrent state."""

    def get_dummy_inputs(self) -> tuple[torch.Tensor]:
        return (torch.zeros(1, self.input_size),)

    @property
    def input_names(self) -> list[str]:
        return ["obs"]

    @property
    def output_names(self) -> list[str]:
        return ["actions"]
