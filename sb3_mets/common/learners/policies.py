"""What the sb3_mets policies share: a lean ``predict`` on each UAV's own observation."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy

__all__ = ["ObsActorMixin", "SharedAgentPolicy", "obs_part"]


def obs_part(observation):
    """The flat per-UAV observation: the ``"obs"`` entry of a Dict observation, or the observation itself."""
    return observation["obs"] if isinstance(observation, dict) else observation


class ObsActorMixin:
    """For SB3 policies whose action depends on the UAV's flat observation only (the actor, or agent Q-network).

    ``predict`` is leaner than ``BasePolicy.predict``, which converts the whole Dict (the state image too) and
    switches training mode on every call; the networks used here have no mode-dependent layers. This keeps a
    UAV's decision time low (``python -m sb3_mets.benchmark latency``).
    """

    observation_space: spaces.Space
    device: th.device

    @property
    def obs_size(self) -> int:
        space = self.observation_space
        return (space["obs"] if isinstance(space, spaces.Dict) else space).shape[0]

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False, action_masks=None):
        """SB3's ``predict``: ``observation`` is the Dict observation, or its flat ``"obs"`` part, for one UAV
        (obs_size,) or a batch (n, obs_size). ``action_masks`` ((9,) or (n, 9), the env's ``action_masks()``), as
        sb3-contrib's ``MaskableActorCriticPolicy.predict`` takes them, go to ``_predict`` (a policy that masks
        takes them there). Returns (actions, state)."""
        obs = np.asarray(obs_part(observation), dtype=np.float32)
        expected = self.obs_size
        if obs.ndim not in (1, 2) or obs.shape[-1] != expected:
            raise ValueError(
                f"observation of shape {obs.shape} is invalid; allowed: ({expected},) for one UAV or (n, {expected})."
            )
        masks = {}
        if action_masks is not None:
            rows = np.asarray(action_masks, dtype=bool).reshape(-1, self.action_space.n)
            masks = {"action_masks": th.as_tensor(rows, device=self.device)}
        with th.inference_mode():
            x = th.as_tensor(obs[None] if obs.ndim == 1 else obs, device=self.device)
            actions = self._predict(x, deterministic, **masks)
        actions = actions.cpu().numpy()
        return (actions[0] if obs.ndim == 1 else actions), state


class SharedAgentPolicy(ObsActorMixin, BasePolicy):
    """What the off-policy learners' policies share: one network for every UAV (``n_agents`` per team) on its
    flat observation, hidden sizes ``net_arch`` (Table 1's hidden size 64: [64, 64]), optionally LayerNorm on the input, and
    Adam with ``foreach`` (one fused update; torch's CPU default is a loop over the parameters)."""

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        n_agents: int = 3,
        net_arch: list[int] | None = None,
        normalize_input: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ) -> None:
        optimizer_kwargs = {"foreach": True, **(optimizer_kwargs or {})}
        super().__init__(observation_space, action_space, optimizer_class=optimizer_class, optimizer_kwargs=optimizer_kwargs)
        self.n_agents = n_agents
        self.net_arch = [64, 64] if net_arch is None else list(net_arch)
        self.normalize_input = normalize_input

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(n_agents=self.n_agents, net_arch=self.net_arch, normalize_input=self.normalize_input)
        return data
