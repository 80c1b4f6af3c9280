"""METS-v1 as a batched vector env over the batched core: every env copy stepped in one NumPy pass.

:class:`METSBatchEnv` has SB3's ``VecEnv`` interface but not its base class, so that a process that only
simulates (an evaluation with the torch-free :mod:`sb3_mets.deploy` actor, a rollout worker) imports
neither SB3 nor torch; :class:`~sb3_mets.envs.native_vec_env.METSVecEnv` is the same env as an SB3
``VecEnv``, what SB3's learners and wrappers take.

The SuperSuit path (:func:`~sb3_mets.envs.vec_env.build_vec_env` with ``vec_env="supersuit"``) runs one
PettingZoo env per copy and a Python loop per agent; this steps all copies of one
:class:`~sb3_mets.envs.core.METSCore` at once. The two are equivalent: slots in the same order (the UAVs
of a copy consecutive), copy i seeded ``seed + i``, the same draws, hence the same observations, rewards,
dones and metrics step for step (``tests/test_native_vec_env.py`` checks it).
"""

from __future__ import annotations

from collections.abc import Sequence
from copy import deepcopy
from typing import Any

import numpy as np

from sb3_mets.envs.config import METSConfig
from sb3_mets.envs.core import CopyView, METSCore
from sb3_mets.envs.mets_v1 import observation_space_for

__all__ = ["METSBatchEnv", "slot_actions"]

#: which slots: None (all), an index, or a sequence of them (SB3's ``VecEnvIndices``)
Indices = None | int | Sequence[int]


class METSBatchEnv:
    """``n_copies`` METS-v1 envs as one vector env of ``n_copies * n_uavs`` slots (parameter sharing), with
    SB3's ``VecEnv`` interface (``reset``, ``step``, ``step_async``/``step_wait``, ``seed``, ``get_attr``,
    ``env_method``, ``render``, ...) and without SB3.

    Time-limit ends are reported as SB3 expects (``done`` with ``info["TimeLimit.truncated"] = True`` and
    ``info["terminal_observation"]``), the copy is reset at once, and the done slots' infos carry the
    episode metrics (docs/environment.md, "Reward and metrics"). ``get_attr``/``env_method`` act on per-copy views
    (:class:`~sb3_mets.envs.core.CopyView`: ``belief_map``, ``metrics()``, ``config``, ...), one per slot.

    :param n_copies: env copies
    :param seed: seed of the first reset (copy i gets ``seed + i``); None: fresh entropy
    :param render_mode: None or ``"rgb_array"`` (``render()`` draws copy 0, as SuperSuit's does)
    :param config: a :class:`METSConfig`, or give its values as keyword arguments
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(
        self,
        n_copies: int = 1,
        seed: int | None = None,
        render_mode: str | None = None,
        config: METSConfig | None = None,
        **kwargs: Any,
    ) -> None:
        if config is not None and kwargs:
            raise ValueError(f"Give either config or keyword values, not both (got config and {sorted(kwargs)}).")
        if not isinstance(n_copies, (int, np.integer)) or n_copies < 1:
            raise ValueError(f"n_copies={n_copies!r} is invalid; allowed: an integer >= 1.")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is invalid; allowed: None, 'rgb_array'.")
        self.config = config if config is not None else METSConfig.from_kwargs(**kwargs)
        self.n_copies = int(n_copies)
        self.n_uavs = self.config.n_uavs
        self.core = METSCore(self.config, self.n_copies)
        self.render_mode = render_mode
        self.num_envs = self.n_copies * self.n_uavs
        self.team_starts = np.arange(0, self.num_envs, self.n_uavs)  # each copy's first slot
        self.observation_space = observation_space_for(self.config)
        self.action_space = _action_space()
        self.reset_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        self._seeds: list[int | None] = [None] * self.num_envs
        self._options: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        self._copy_seeds: list[int | None] | None = None
        self._views = [CopyView(self.core, i) for i in range(self.n_copies)]
        self._actions: np.ndarray | None = None
        self._history: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in range(self.n_copies)]
        self._renderer = None
        if seed is not None:
            self.seed(seed)

    # ------------------------------------------------------------------ VecEnv API
    def step(self, actions: np.ndarray):
        """Step every slot: ``(observations, rewards, dones, infos)``, as SB3's ``VecEnv.step``."""
        self.step_async(actions)
        return self.step_wait()

    def _reset_seeds(self) -> None:
        self._seeds = [None] * self.num_envs

    def _reset_options(self) -> None:
        self._options = [{} for _ in range(self.num_envs)]

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Options for the next reset (kept as SB3 keeps them; the METS reset takes none)."""
        options = {} if options is None else options
        self._options = deepcopy([options] * self.num_envs if isinstance(options, dict) else options)

    def _get_indices(self, indices: Indices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next reset: copy i gets ``seed + i`` (its UAV slots share it), as the SuperSuit path."""
        self._copy_seeds = None if seed is None else [int(seed) + i for i in range(self.n_copies)]
        return [None if seed is None else int(seed) + s // self.n_uavs for s in range(self.num_envs)]

    def reset(self):
        if self._copy_seeds is not None:
            self.core.seed(self._copy_seeds)
            self._copy_seeds = None
        self.core.reset()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._record(np.arange(self.n_copies), start=True)
        self._reset_seeds()
        self._reset_options()
        return self._observe()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        a = slot_actions(self._actions, self.num_envs)
        reward, done = self.core.step(a.reshape(self.n_copies, self.n_uavs))
        self._record(np.arange(self.n_copies))
        obs = self._observe()
        U = self.n_uavs
        rewards = self.core.uav_rewards(reward).astype(np.float32).reshape(-1)
        dones = np.repeat(done, U)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        ended = np.flatnonzero(done)
        if ended.size:
            for i, metrics in zip(ended, self.core.metrics_of(ended)):
                for s in range(i * U, (i + 1) * U):
                    infos[s] = {**metrics, "terminal_observation": _row(obs, s), "TimeLimit.truncated": True}
            self.core.reset(ended)
            self._record(ended, start=True)
            obs = self._observe()
        return obs, rewards, dones, infos

    def _observe(self):
        obs = self.core.observe()
        if isinstance(obs, dict):
            return {k: v.reshape(self.num_envs, *v.shape[2:]) for k, v in obs.items()}
        return obs.reshape(self.num_envs, -1)

    def close(self) -> None:
        self._renderer = None

    # ------------------------------------------------------------------ attributes, per slot
    def _slot_views(self, indices: Indices) -> list[CopyView]:
        return [self._views[s // self.n_uavs] for s in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: Indices = None) -> list[Any]:
        if attr_name == "render_mode":
            return [self.render_mode for _ in self._get_indices(indices)]
        return [getattr(view, attr_name) for view in self._slot_views(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Indices = None) -> None:
        raise AttributeError(f"{type(self).__name__} attributes are read-only views (tried to set {attr_name!r}).")

    def env_method(self, method_name: str, *method_args, indices: Indices = None, **method_kwargs) -> list[Any]:
        if method_name == "action_masks":  # one row per slot (a copy's view holds all its UAVs' rows)
            masks = self.action_masks()
            return [masks[s] for s in self._get_indices(indices)]
        return [getattr(view, method_name)(*method_args, **method_kwargs) for view in self._slot_views(indices)]

    def action_masks(self) -> np.ndarray:
        """(num_envs, 9): each slot's moves that do not end within ``d_safe`` of a known obstacle ("stay"
        always allowed), what sb3-contrib's MaskablePPO reads through ``env_method("action_masks")``."""
        return self.core.action_masks().reshape(self.num_envs, 9)

    def env_is_wrapped(self, wrapper_class, indices: Indices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    # ------------------------------------------------------------------ pictures
    def _record(self, copies: np.ndarray, start: bool = False) -> None:
        if self.render_mode is None:
            return
        for i in copies:
            snapshot = (self.core.uav_xy[i].copy(), self.core.targets.xy[i].copy())
            if start:
                self._history[i] = [snapshot]
            else:
                self._history[i].append(snapshot)

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One picture per slot: its copy's (the UAVs of a copy share one)."""
        if self.render_mode is None:
            return [None] * self.num_envs
        pictures = [self._picture(i) for i in range(self.n_copies)]
        return [pictures[s // self.n_uavs] for s in range(self.num_envs)]

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """The picture of copy 0 (as SuperSuit's VecEnv gives its first env's)."""
        if self.render_mode is None:
            return None
        return self._picture(0)

    def _picture(self, i: int) -> np.ndarray:
        from sb3_mets.envs.rendering import METSRenderer

        if self._renderer is None:
            self._renderer = METSRenderer(self.config)
        return self._renderer.draw(self.core, i, self._history[i])


def slot_actions(actions, num_envs: int) -> np.ndarray:
    """A VecEnv's actions as (num_envs,), one per slot, or a ValueError naming the shape allowed."""
    a = np.asarray(actions)
    if a.shape not in ((num_envs,), (num_envs, 1)):
        raise ValueError(f"actions of shape {a.shape} are invalid; allowed: ({num_envs},), one per slot.")
    return a.reshape(-1)


def _action_space():
    from gymnasium import spaces

    return spaces.Discrete(9)


def _row(obs, s: int):
    if isinstance(obs, dict):
        return {k: v[s] for k, v in obs.items()}
    return obs[s]
