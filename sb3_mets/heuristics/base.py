"""What the planners share: built from a METS VecEnv, acting on its batched observations with SB3's
``predict`` signature, so that evaluation runs them exactly as it runs a learned model."""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_mets.envs.config import METSConfig
from sb3_mets.envs.layout import ObservationLayout

__all__ = ["HeuristicPolicy", "config_of"]


def config_of(env: Any) -> METSConfig:
    """The :class:`METSConfig` behind a METS VecEnv, PettingZoo env or config."""
    if isinstance(env, METSConfig):
        return env
    for attr in ("mets_config", "config"):
        cfg = getattr(env, attr, None)
        if isinstance(cfg, METSConfig):
            return cfg
    if hasattr(env, "get_attr"):
        return env.get_attr("config")[0]
    raise TypeError(f"Cannot find a METS config on {type(env).__name__}; pass a METS env, VecEnv or METSConfig.")


class HeuristicPolicy:
    """Base of the non-learning planners. ``policy.predict(obs)`` returns ``(actions, None)`` as SB3 models do.

    :param env: the METS VecEnv (or PettingZoo env, or config) the planner acts in
    """

    #: its name in tables and figures
    label: str = "planner"

    def __init__(self, env: Any) -> None:
        self.config = config_of(env)
        self.layout = ObservationLayout.of(self.config)
        self.n_uavs = self.config.n_uavs

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        return self._act(self._flat(observation)).astype(np.int64), state

    def _flat(self, obs: Any) -> np.ndarray:
        """The flat part of a batch of observations (the ``"obs"`` key of the Dict variant), (n, obs_size)."""
        if isinstance(obs, dict):
            obs = obs["obs"]
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim == 1:
            obs = obs[None]
        if obs.shape[-1] != self.layout.size:
            raise ValueError(f"observations of width {obs.shape[-1]} do not match this scenario's {self.layout.size}.")
        return obs

    def _cells(self, flat: np.ndarray, part: str) -> np.ndarray:
        """Integer cells (n, k, 2) from the scaled locations of ``part`` (``own_cell`` or ``other_cells``)."""
        nx, ny = self.config.grid_size
        loc = flat[:, self.layout[part]].reshape(len(flat), -1, 2) * np.array([max(nx - 1, 1), max(ny - 1, 1)])
        return np.rint(loc).astype(np.int64)

    def _act(self, flat: np.ndarray) -> np.ndarray:
        raise NotImplementedError
