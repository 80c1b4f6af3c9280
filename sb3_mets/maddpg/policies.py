"""MADDPG/MATD3 networks on discrete moves: Gumbel-softmax actors and centralized critics on the joint action."""

from __future__ import annotations

import copy
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.common.utils import polyak_update
from torch import nn
from torch.nn import functional as F

from sb3_mets.common.learners.policies import SharedAgentPolicy, obs_part
from sb3_mets.common.nets.mlp import StateEncoder, mlp
from sb3_mets.common.nets.team_state import team_state, team_state_shape

__all__ = ["CentralCritic", "MADDPGPolicy", "gumbel_softmax_actions"]


def gumbel_softmax_actions(logits: th.Tensor, temperature: float = 1.0) -> th.Tensor:
    """One-hot samples of the categorical ``softmax(logits)`` with straight-through gradients: the forward
    value is exactly one-hot, the gradient that of the relaxed sample (Jang et al. 2017)."""
    return F.gumbel_softmax(logits, tau=temperature, hard=True, dim=-1)


class CentralCritic(nn.Module):
    """Q(s, a_1..a_U): the team state encoded once, then an MLP on the encoding and the joint one-hot action.

    The state encoding is separate so that an actor update, which values U joint actions per state (each
    UAV's own action replaced by its actor's), encodes each state once.
    """

    def __init__(self, state_shape: tuple[int, ...], n_agents: int, n_actions: int, net_arch: list[int]) -> None:
        super().__init__()
        self.encoder = StateEncoder(state_shape, net_arch[0])
        self.head = mlp(net_arch[0] + n_agents * n_actions, net_arch[1:], 1)

    def forward(self, state_features: th.Tensor, joint_actions: th.Tensor) -> th.Tensor:
        """(..., F) encoded states and (..., U, A) one-hot actions -> (...) values."""
        return self.head(th.cat([state_features, joint_actions.flatten(-2)], dim=-1)).squeeze(-1)


class MADDPGPolicy(SharedAgentPolicy):
    """A shared actor π(o_i) -> logits of the 9 moves, ``n_critics`` centralized critics, and their targets.

    One critic set for the team (not one per UAV): the reward is the team's, so every UAV's centralized
    critic of MADDPG would learn the same function.

    :param n_agents: UAVs per team
    :param net_arch: the actor's hidden sizes (Table 1: hidden 64)
    :param critic_net_arch: the critic's: state encoding width, then the head's hidden sizes
    :param n_critics: 1 (MADDPG) or 2 (MATD3's twins)
    :param critic_lr_scale: the critic's learning rate relative to the actor's
    """

    optimizer_names = ("actor_optimizer", "critic_optimizer")

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        n_agents: int = 3,
        net_arch: list[int] | None = None,
        critic_net_arch: list[int] | None = None,
        n_critics: int = 1,
        critic_lr_scale: float = 1.0,
        normalize_input: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(
            observation_space, action_space, n_agents, net_arch, normalize_input, optimizer_class, optimizer_kwargs
        )
        if not isinstance(observation_space, spaces.Dict) or "state" not in observation_space.spaces:
            raise ValueError("MADDPG's centralized critic reads the global state: make the env with obs_type='dict'.")
        self.n_critics, self.critic_lr_scale = n_critics, critic_lr_scale
        self.critic_net_arch = [64, 64] if critic_net_arch is None else list(critic_net_arch)
        n_actions = int(action_space.n)
        team_shape = team_state_shape(observation_space["state"].shape)
        self.actor = mlp(self.obs_size, self.net_arch, n_actions, normalize_input)
        self.critics = nn.ModuleList(
            CentralCritic(team_shape, n_agents, n_actions, self.critic_net_arch) for _ in range(n_critics)
        )
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critics_target = copy.deepcopy(self.critics).requires_grad_(False)
        lr = lr_schedule(1)
        self.actor_optimizer = self.optimizer_class(self.actor.parameters(), lr=lr, **self.optimizer_kwargs)
        self.critic_optimizer = self.optimizer_class(
            self.critics.parameters(), lr=lr * critic_lr_scale, **self.optimizer_kwargs
        )

    def update_targets(self, tau: float) -> None:
        polyak_update(self.actor.parameters(), self.actor_target.parameters(), tau)
        polyak_update(self.critics.parameters(), self.critics_target.parameters(), tau)

    #: what :meth:`actor_module` outputs (the ONNX export records it)
    actor_output = "logits"

    def actor_module(self) -> nn.Module:
        """What a UAV runs to act: flat observation (n, obs_size) -> logits of the 9 moves (n, 9)."""
        return self.actor

    def logits(self, obs: th.Tensor, target: bool = False) -> th.Tensor:
        """(..., obs_size) -> (..., 9) unnormalized log-probabilities."""
        return (self.actor_target if target else self.actor)(obs.float())

    def values(self, state_obs: th.Tensor, joint_actions: th.Tensor, target: bool = False) -> list[th.Tensor]:
        """Every critic's Q(s, a) from slot 0's agent-specific state image and (N, U, A) one-hot actions."""
        state = team_state(state_obs)
        return [critic(critic.encoder(state), joint_actions) for critic in (self.critics_target if target else self.critics)]

    def _predict(self, observation, deterministic: bool = True) -> th.Tensor:
        logits = self.logits(obs_part(observation))
        if deterministic:
            return logits.argmax(dim=-1)
        return th.multinomial(th.softmax(logits, dim=-1), 1).squeeze(-1)

    def forward(self, observation, deterministic: bool = True) -> th.Tensor:
        return self._predict(observation, deterministic)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(critic_net_arch=self.critic_net_arch, n_critics=self.n_critics, critic_lr_scale=self.critic_lr_scale)
        return data
