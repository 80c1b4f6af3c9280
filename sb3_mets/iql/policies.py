"""The agent Q-network policy shared by IQL and QMIX: one Q-network for every UAV (parameter sharing)."""

from __future__ import annotations

import copy
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.common.utils import polyak_update

from sb3_mets.common.learners.policies import SharedAgentPolicy, obs_part
from sb3_mets.common.nets.mlp import mlp

__all__ = ["AgentQPolicy"]


class AgentQPolicy(SharedAgentPolicy):
    """Q(o_i, ·) over the 9 moves from a UAV's flat observation, and its target copy.

    :param observation_space: the VecEnv's slot observation space (flat Box, or Dict with "obs")
    :param action_space: Discrete(9)
    :param lr_schedule: learning-rate schedule
    :param n_agents: UAVs per team
    :param net_arch: hidden sizes (Table 1: hidden 64)
    :param normalize_input: LayerNorm on the observation first
    """

    #: optimizers saved with the model
    optimizer_names = ("optimizer",)

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        n_agents: int = 3,
        net_arch: list[int] | None = None,
        normalize_input: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(
            observation_space, action_space, n_agents, net_arch, normalize_input, optimizer_class, optimizer_kwargs
        )
        self.q_net = mlp(self.obs_size, self.net_arch, int(action_space.n), normalize_input)
        self._build_extra()
        self.q_net_target = copy.deepcopy(self.q_net)
        self._copy_extra_targets()
        for target in self.target_modules():
            target.requires_grad_(False)
        self.optimizer = self.optimizer_class(self.trainable_parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    # hooks for QMIX's mixer
    def _build_extra(self) -> None:
        pass

    def _copy_extra_targets(self) -> None:
        pass

    def online_modules(self) -> list[th.nn.Module]:
        return [self.q_net]

    def target_modules(self) -> list[th.nn.Module]:
        return [self.q_net_target]

    def trainable_parameters(self) -> list[th.nn.Parameter]:
        return [p for m in self.online_modules() for p in m.parameters()]

    def update_targets(self, tau: float) -> None:
        for online, target in zip(self.online_modules(), self.target_modules(), strict=True):
            polyak_update(online.parameters(), target.parameters(), tau)

    #: what :meth:`actor_module` outputs (the ONNX export records it)
    actor_output = "q_values"

    def actor_module(self) -> th.nn.Module:
        """What a UAV runs to act: flat observation (n, obs_size) -> Q-values of the 9 moves (n, 9)."""
        return self.q_net

    def q_values(self, obs: th.Tensor, target: bool = False) -> th.Tensor:
        """(..., obs_size) -> (..., 9)."""
        return (self.q_net_target if target else self.q_net)(obs)

    def next_values(self, next_obs: th.Tensor, double_q: bool = True) -> th.Tensor:
        """max_a Q_target(o', a) per UAV, (..., obs_size) -> (...); with ``double_q`` the online network picks a."""
        next_target = self.q_values(next_obs, target=True)
        if not double_q:
            return next_target.max(dim=-1).values
        pick = self.q_values(next_obs).argmax(dim=-1, keepdim=True)
        return next_target.gather(-1, pick).squeeze(-1)

    def _predict(self, observation, deterministic: bool = True) -> th.Tensor:
        return self.q_values(obs_part(observation).float()).argmax(dim=-1)

    def forward(self, observation, deterministic: bool = True) -> th.Tensor:
        return self._predict(observation, deterministic)
