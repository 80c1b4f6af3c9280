"""What the planners share: built from a METS VecEnv, acting on its batched observations with SB3's
``predict`` signature, so that evaluation runs them exactly as it runs a learned model."""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_mets.envs.config import METSConfig

__all__ = ["HeuristicPolicy", "ObservationLayout", "config_of"]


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


class ObservationLayout:
    """Slices of the flat observation (SPEC §3): belief map, LSFV, [GCLA zones], own cell, other cells,
    [agent id]."""

    def __init__(self, config: METSConfig) -> None:
        self.config = config
        C, W = config.n_cells, config.lsfv_size**2
        self.belief = slice(0, C)
        self.lsfv = slice(C, C + W)
        pos = C + W
        self.zones = slice(pos, pos + 9) if config.gcla else None
        pos += 9 if config.gcla else 0
        self.own = slice(pos, pos + 2)
        self.others = slice(pos + 2, pos + 2 * config.n_uavs)
        end = pos + 2 * config.n_uavs
        self.agent_id = slice(end, end + config.n_uavs) if config.agent_id else None

    def as_dict(self) -> dict[str, list[int] | None]:
        """Each part's [start, stop) in the flat observation (None for a part this scenario lacks)."""
        parts = ("belief", "lsfv", "zones", "own", "others", "agent_id")
        return {p: None if getattr(self, p) is None else [getattr(self, p).start, getattr(self, p).stop] for p in parts}

    def flat(self, obs: Any) -> np.ndarray:
        """The flat part of a batch of observations (the ``"obs"`` key of the Dict variant), (n, obs_size)."""
        if isinstance(obs, dict):
            obs = obs["obs"]
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim == 1:
            obs = obs[None]
        if obs.shape[-1] != self.config.obs_size:
            raise ValueError(f"observations of width {obs.shape[-1]} do not match this scenario's {self.config.obs_size}.")
        return obs

    def cells(self, flat: np.ndarray, part: slice) -> np.ndarray:
        """Integer cells (n, k, 2) from scaled locations."""
        nx, ny = self.config.grid_size
        loc = flat[:, part].reshape(len(flat), -1, 2) * np.array([max(nx - 1, 1), max(ny - 1, 1)])
        return np.rint(loc).astype(np.int64)


class HeuristicPolicy:
    """Base of the non-learning planners. ``policy.predict(obs)`` returns ``(actions, None)`` as SB3 models do.

    :param env: the METS VecEnv (or PettingZoo env, or config) the planner acts in
    """

    def __init__(self, env: Any) -> None:
        self.config = config_of(env)
        self.layout = ObservationLayout(self.config)
        self.n_uavs = self.config.n_uavs

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        flat = self.layout.flat(observation)
        return self._act(flat).astype(np.int64), state

    def _act(self, flat: np.ndarray) -> np.ndarray:
        raise NotImplementedError
