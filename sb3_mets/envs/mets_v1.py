"""METS-v1: the multi-UAV escape target search scenario as a PettingZoo ParallelEnv.

The env is a view of a one-copy :class:`~sb3_mets.envs.core.METSCore`; every mechanic lives there.

>>> from sb3_mets.envs import mets_v1
>>> env = mets_v1.parallel_env(gcla=True)
>>> obs, infos = env.reset(seed=1)
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from sb3_mets.envs.config import METSConfig
from sb3_mets.envs.core import CopyViews, METSCore
from sb3_mets.envs.ego import EgoLayout
from sb3_mets.envs.layout import StateLayout

__all__ = ["parallel_env", "raw_env", "env", "METSParallelEnv", "observation_space_for", "state_space_for"]


def observation_space_for(config: METSConfig) -> spaces.Space:
    """One UAV's observation space: a flat Box, or Dict {"obs", "state"} when ``obs_type="dict"``; the ego
    observation's Box (``"ego"``), or Dict {"obs": it, "state": the team's map} (``"ego_dict"``)."""
    if config.obs_type in ("ego", "ego_dict"):
        ego = spaces.Box(low=0.0, high=1.0, shape=(config.ego_size,), dtype=np.float32)
        if config.obs_type == "ego":
            return ego
        team = spaces.Box(low=0.0, high=1.0, shape=(EgoLayout.of(config).state_size,), dtype=np.float32)
        return spaces.Dict({"obs": ego, "state": team})
    flat = spaces.Box(low=-1.0, high=1.0, shape=(config.obs_size,), dtype=np.float32)
    if config.obs_type == "flat":
        return flat
    state = spaces.Box(low=0.0, high=1.0, shape=(config.state_channels, *config.grid_size), dtype=np.float32)
    return spaces.Dict({"obs": flat, "state": state})


def state_space_for(config: METSConfig) -> spaces.Box:
    """The space of ``state()``: the team's planes (``StateLayout.of(config, team=True)``, see
    :meth:`METSCore.shared_state`)."""
    planes = StateLayout.of(config, team=True).n_planes
    return spaces.Box(low=0.0, high=1.0, shape=(planes, *config.grid_size), dtype=np.float32)


class METSParallelEnv(CopyViews, ParallelEnv):
    """N_u UAVs search a grid for targets that flee when they notice a UAV (docs/environment.md, "The scenario"
    to "Reward and metrics").

    Read-only views for tests and tools (``belief_map``, ``uav_cells``, ``target_cells``, ...,
    ``metrics()``) come from :class:`~sb3_mets.envs.core.CopyViews`.

    :param render_mode: None, ``"rgb_array"`` (an H × W × 3 uint8 picture, as the paper's Fig. 10) or
        ``"human"`` (a matplotlib window)
    :param config: a :class:`METSConfig`; or give its values as keyword arguments
    """

    metadata = {"name": "mets_v1", "render_modes": ["human", "rgb_array"], "render_fps": 4, "is_parallelizable": True}
    copy_index = 0

    def __init__(self, render_mode: str | None = None, config: METSConfig | None = None, **kwargs: Any) -> None:
        if config is not None and kwargs:
            raise ValueError(f"Give either config or keyword values, not both (got config and {sorted(kwargs)}).")
        self.config = config if config is not None else METSConfig.from_kwargs(**kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is invalid; allowed: None, 'human', 'rgb_array'.")
        self.render_mode = render_mode
        self.core = METSCore(self.config, 1)
        self.possible_agents = [f"uav_{i}" for i in range(self.config.n_uavs)]
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self._obs_space = observation_space_for(self.config)
        self._act_space = spaces.Discrete(9)
        self.state_space = state_space_for(self.config)
        self._history: list[tuple[np.ndarray, np.ndarray]] = []
        self._renderer = None
        self._seeded = False

    # ------------------------------------------------------------------ spaces (the same object every call)
    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space:
        return self._act_space

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None or not self._seeded:
            self.core.seed([seed])
            self._seeded = True
        self.core.reset()
        self.agents = self.possible_agents[:]
        self._history = [self._snapshot()]
        obs = self._observe()
        return obs, {a: {} for a in self.agents}

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first.")
        missing = [a for a in self.agents if a not in actions]
        unknown = [a for a in actions if a not in self.agent_name_mapping]
        if missing or unknown:
            raise ValueError(f"actions must have one entry per agent {self.agents}; missing {missing}, unknown {unknown}.")
        try:
            batch = np.array([[actions[a] for a in self.possible_agents]])
        except (TypeError, ValueError) as err:
            raise ValueError(f"actions {actions!r} are invalid; allowed: one integer 0..8 per agent.") from err
        reward, done = self.core.step(batch)
        if self.render_mode is not None:  # trails for the picture
            self._history.append(self._snapshot())
        obs = self._observe()
        r = self.core.uav_rewards(reward)[0]
        truncated = bool(done[0])
        agents = self.agents
        rewards = {a: float(r[self.agent_name_mapping[a]]) for a in agents}
        terminations = {a: False for a in agents}
        truncations = {a: truncated for a in agents}
        if truncated:
            metrics = self.core.metrics(0)
            infos = {a: dict(metrics) for a in agents}
            self.agents = []
        else:
            infos = {a: {} for a in agents}
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _observe(self) -> dict:
        obs = self.core.observe()
        if isinstance(obs, dict):
            return {a: {k: v[0, i] for k, v in obs.items()} for i, a in enumerate(self.possible_agents)}
        return {a: obs[0, i] for i, a in enumerate(self.possible_agents)}

    def action_mask(self, agent: str) -> np.ndarray:
        """(9,) the moves ``agent`` may take without ending within ``d_safe`` of a known obstacle ("stay" always
        allowed); ``action_masks()`` gives every UAV's, (n_uavs, 9) in agent order."""
        return self.action_masks()[self.agent_name_mapping[agent]]

    def state(self) -> np.ndarray:
        """The global state (docs/environment.md, "Observation and state"): the team's planes, see
        :meth:`METSCore.shared_state`."""
        return self.core.shared_state()[0]

    def _snapshot(self) -> tuple[np.ndarray, np.ndarray]:
        c = self.core
        return c.uav_xy[0].copy(), c.targets.xy[0].copy()

    def render(self):
        if self.render_mode is None:
            warnings.warn(
                "render() called without a render_mode; make the env with render_mode='rgb_array' or 'human'.", stacklevel=2
            )
            return None
        from sb3_mets.envs.rendering import METSRenderer

        if self._renderer is None:
            self._renderer = METSRenderer(self.config, human=self.render_mode == "human")
        image = self._renderer.draw(self.core, 0, self._history)
        return None if self.render_mode == "human" else image  # "human" shows the picture and returns nothing

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def parallel_env(render_mode: str | None = None, **kwargs: Any) -> METSParallelEnv:
    """The METS-v1 parallel env, made from config keywords (docs/environment.md, "The scenario"), e.g.
    ``parallel_env(gcla=True)``: the env itself (it is parallel by nature, all UAVs move at once)."""
    return METSParallelEnv(render_mode=render_mode, **kwargs)


def raw_env(render_mode: str | None = None, **kwargs: Any):
    """The unwrapped AEC form of :func:`parallel_env` (PettingZoo's ``parallel_to_aec_wrapper``, which its
    ``parallel_to_aec`` wraps in an ``OrderEnforcingWrapper``), as PettingZoo's ``raw_env`` of a parallel env is."""
    from pettingzoo.utils.conversions import parallel_to_aec_wrapper

    return parallel_to_aec_wrapper(parallel_env(render_mode=render_mode, **kwargs))


def env(render_mode: str | None = None, **kwargs: Any):
    """The AEC form with PettingZoo's checks (``AssertOutOfBoundsWrapper``, ``OrderEnforcingWrapper``), for tools
    that want one: PettingZoo's ``env()``."""
    from pettingzoo.utils import wrappers

    return wrappers.OrderEnforcingWrapper(wrappers.AssertOutOfBoundsWrapper(raw_env(render_mode=render_mode, **kwargs)))
