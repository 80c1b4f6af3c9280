"""METS-v1 as a single-agent Gymnasium env over the joint action (what ``gymnasium.make("METS-v1")`` gives).

The team is one agent: observations are stacked per UAV, the action is one move per UAV, the reward is the
shared reward of Eq. 10. Useful for centralized planners and Gymnasium tooling; the learners of this
package use the parameter-shared VecEnvs instead.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_mets.envs.config import METSConfig
from sb3_mets.envs.core import METSCore
from sb3_mets.envs.mets_v1 import observation_space_for

__all__ = ["METSJointEnv"]


class METSJointEnv(gym.Env):
    """The whole UAV team as one Gymnasium agent. Keyword arguments are METS config values
    (docs/environment.md, "The scenario")."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        self.config = METSConfig.from_kwargs(**kwargs)
        if self.config.reward_split != "shared":
            raise ValueError(
                f"METSJointEnv: reward_split={self.config.reward_split!r} is invalid; allowed: 'shared' (the team is "
                "one agent, whose reward is the team's R)."
            )
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is invalid; allowed: None, 'rgb_array'.")
        self.render_mode = render_mode
        self.core = METSCore(self.config, 1)
        U = self.config.n_uavs
        one = observation_space_for(self.config)
        if isinstance(one, spaces.Dict):
            self.observation_space = spaces.Dict(
                {k: spaces.Box(np.stack([s.low] * U), np.stack([s.high] * U), dtype=np.float32) for k, s in one.spaces.items()}
            )
        else:
            self.observation_space = spaces.Box(np.stack([one.low] * U), np.stack([one.high] * U), dtype=np.float32)
        self.action_space = spaces.MultiDiscrete([9] * U)
        self._renderer = None
        self._history: list = []

    def _obs(self):
        obs = self.core.observe()
        return {k: v[0] for k, v in obs.items()} if isinstance(obs, dict) else obs[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # the core's own generator, seeded from Gymnasium's so that seed=None continues the stream
        self.core.seed([int(self.np_random.integers(2**63 - 1))])
        self.core.reset()
        self._history = [(self.core.uav_xy[0].copy(), self.core.targets.xy[0].copy())]
        return self._obs(), {}

    def step(self, action):
        reward, done = self.core.step(np.asarray(action).reshape(1, -1))
        self._history.append((self.core.uav_xy[0].copy(), self.core.targets.xy[0].copy()))
        truncated = bool(done[0])
        info = self.core.metrics(0) if truncated else {}
        return self._obs(), float(reward[0]), False, truncated, info

    def render(self):
        if self.render_mode is None:
            return None
        from sb3_mets.envs.rendering import METSRenderer

        if self._renderer is None:
            self._renderer = METSRenderer(self.config)
        return self._renderer.draw(self.core, 0, self._history)
