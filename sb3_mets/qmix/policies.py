"""QMIX's networks: the shared agent Q-network and a monotonic mixer whose weights come from hypernetworks."""

from __future__ import annotations

import copy

import torch as th
from torch import nn
from torch.nn import functional as F

from sb3_mets.common.nets.mlp import StateEncoder
from sb3_mets.common.nets.team_state import team_state, team_state_shape
from sb3_mets.iql.policies import AgentQPolicy

__all__ = ["QMixer", "QMIXPolicy"]


class QMixer(nn.Module):
    """Q_tot(Q_1..Q_U, s), monotonic in every Q_i (Rashid et al. 2018).

    The state is encoded once (:class:`StateEncoder`) and hypernetworks give the mixing weights from it:
    W1 = |h_w1(s)| (U × E), b1 = h_b1(s), W2 = |h_w2(s)| (E × 1), b2 = V(s);
    Q_tot = ELU(Q W1 + b1) W2 + b2. The absolute values make every ∂Q_tot/∂Q_i >= 0.

    :param n_agents: U
    :param state_shape: the team state image (C, H, W)
    :param embed_dim: E, the mixing layer's width
    :param hypernet_dim: the state encoding's width
    """

    def __init__(self, n_agents: int, state_shape: tuple[int, ...], embed_dim: int = 32, hypernet_dim: int = 64) -> None:
        super().__init__()
        self.n_agents, self.embed_dim = n_agents, embed_dim
        self.state_encoder = StateEncoder(state_shape, hypernet_dim)
        self.hyper_w1 = nn.Linear(hypernet_dim, n_agents * embed_dim)
        self.hyper_b1 = nn.Linear(hypernet_dim, embed_dim)
        self.hyper_w2 = nn.Linear(hypernet_dim, embed_dim)
        self.hyper_b2 = nn.Sequential(nn.Linear(hypernet_dim, embed_dim), nn.ReLU(), nn.Linear(embed_dim, 1))

    def forward(self, agent_qs: th.Tensor, state: th.Tensor) -> th.Tensor:
        """(N, U) agent values and (N, C, H, W) team states -> (N,) Q_tot."""
        n = agent_qs.shape[0]
        h = self.state_encoder(state)
        w1 = self.hyper_w1(h).abs().view(n, self.n_agents, self.embed_dim)
        b1 = self.hyper_b1(h).view(n, 1, self.embed_dim)
        hidden = F.elu(th.bmm(agent_qs.view(n, 1, self.n_agents), w1) + b1)
        w2 = self.hyper_w2(h).abs().view(n, self.embed_dim, 1)
        return (th.bmm(hidden, w2).view(n) + self.hyper_b2(h).view(n)).view(n)


class QMIXPolicy(AgentQPolicy):
    """:class:`AgentQPolicy` plus the mixer and its target (``mixer_embed_dim``, ``hypernet_dim``)."""

    def __init__(self, *args, mixer_embed_dim: int = 32, hypernet_dim: int = 64, **kwargs) -> None:
        self.mixer_embed_dim, self.hypernet_dim = mixer_embed_dim, hypernet_dim
        super().__init__(*args, **kwargs)

    def _build_extra(self) -> None:
        team_shape = team_state_shape(self.observation_space["state"].shape)
        self.mixer = QMixer(self.n_agents, team_shape, self.mixer_embed_dim, self.hypernet_dim)

    def _copy_extra_targets(self) -> None:
        self.mixer_target = copy.deepcopy(self.mixer)

    def online_modules(self) -> list[nn.Module]:
        return [self.q_net, self.mixer]

    def target_modules(self) -> list[nn.Module]:
        return [self.q_net_target, self.mixer_target]

    def q_tot(self, agent_qs: th.Tensor, state_obs: th.Tensor, target: bool = False) -> th.Tensor:
        """Q_tot from the chosen agent values and slot 0's agent-specific state image (made the team's)."""
        return (self.mixer_target if target else self.mixer)(agent_qs, team_state(state_obs))

    def _get_constructor_parameters(self):
        data = super()._get_constructor_parameters()
        data.update(mixer_embed_dim=self.mixer_embed_dim, hypernet_dim=self.hypernet_dim)
        return data
