"""Many scenarios in one SB3 VecEnv (docs/environment.md, "Scenario ranges"): the env copies fly teams of
different sizes, and each group of copies draws a new map, target count and episode length at every episode.

The VecEnv's slots are fixed, as SB3 needs: the copies take the team sizes of ``ScenarioRanges.team_sizes``,
the copies of one size form a group in consecutive slots (``team_starts``: each copy's first slot), and a group
is one :class:`~sb3_mets.envs.core.METSCore` of its own scenario, made again when its episodes end. The copies of
a group share the scenario, not the layout: one batched core steps them together, as the native VecEnv steps its
copies (a core per copy costs twice as much a step). The observation is the ego one (``obs_type`` "ego" or
"ego_dict"), whose shape no scenario changes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from sb3_mets.envs.batch_env import slot_actions
from sb3_mets.envs.config import METSConfig
from sb3_mets.envs.core import METSCore
from sb3_mets.envs.mets_v1 import observation_space_for
from sb3_mets.envs.scenarios import ScenarioRanges

__all__ = ["METSMixedVecEnv"]


class METSMixedVecEnv(VecEnv):
    """``n_copies`` METS-v1 envs whose scenarios are drawn from ``config.scenario_ranges``, as one SB3 VecEnv of
    one slot per UAV.

    Group g (the copies of the g-th team size) draws from its own generator, seeded ``seed + g`` (its scenarios,
    then each episode's core seed), so a seeded VecEnv repeats. Time-limit ends are reported as SB3 expects
    (``TimeLimit.truncated``, ``terminal_observation``) with the episode metrics in the done slots' infos, as the
    native VecEnv does.

    :param n_copies: env copies (teams)
    :param config: the scenario values besides the drawn ones, with ``scenario_ranges``
    :param seed: seed of the first reset, or None (fresh entropy)
    """

    metadata = {"render_modes": []}

    def __init__(self, n_copies: int, config: METSConfig, seed: int | None = None) -> None:
        if config.scenario_ranges is None:
            raise ValueError("METSMixedVecEnv needs config.scenario_ranges; without them use METSVecEnv.")
        if not isinstance(n_copies, (int, np.integer)) or n_copies < 1:
            raise ValueError(f"n_copies={n_copies!r} is invalid; allowed: an integer >= 1.")
        self.config = config
        self.ranges = ScenarioRanges.of(config.scenario_ranges)
        self.n_copies = int(n_copies)
        sizes = self.ranges.team_sizes(self.n_copies)
        #: (team size, copies) of each group, in slot order
        self.groups = [(u, sizes.count(u)) for u in sorted(set(sizes))]
        self.team_sizes = np.array(sorted(sizes))
        self.team_starts = np.concatenate([[0], np.cumsum(self.team_sizes)[:-1]])
        self._group_slots = np.cumsum([0] + [u * m for u, m in self.groups])
        self.render_mode = None
        self._base = config.fixed()
        self.cores: list[METSCore] = []
        self._rngs = [np.random.default_rng() for _ in self.groups]
        self._actions: np.ndarray | None = None
        super().__init__(int(self.team_sizes.sum()), observation_space_for(self._base), spaces.Discrete(9))
        self._dict = isinstance(self.observation_space, spaces.Dict)
        if seed is not None:
            self.seed(seed)

    # ------------------------------------------------------------------ scenarios
    def group_config(self, g: int) -> METSConfig:
        """Group ``g``'s scenario now."""
        return self.cores[g].config

    def _new_episode(self, g: int) -> METSCore:
        """Group ``g``'s next scenario, drawn from its generator, as a reset core."""
        rng = self._rngs[g]
        size, copies = self.groups[g]
        core = METSCore(self._base.replace(n_uavs=size, **self.ranges.draw(rng)), copies)
        core.seed([int(v) for v in rng.integers(2**63 - 1, size=copies)])
        core.reset()
        return core

    # ------------------------------------------------------------------ VecEnv API
    def seed(self, seed: int | None = None):
        """Seed the next reset: group g's generator gets ``seed + g``."""
        self._rngs = [np.random.default_rng(None if seed is None else int(seed) + g) for g in range(len(self.groups))]
        groups = np.repeat(np.arange(len(self.groups)), [u * m for u, m in self.groups])
        return [None if seed is None else int(seed) + int(g) for g in groups]

    def reset(self):
        self.cores = [self._new_episode(g) for g in range(len(self.groups))]
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self._observe()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        a = slot_actions(self._actions, self.num_envs)
        rewards = np.empty(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        ended = []
        for g, (core, (size, copies)) in enumerate(zip(self.cores, self.groups)):
            first, last = self._group_slots[g], self._group_slots[g + 1]
            reward, done = core.step(a[first:last].reshape(copies, size))
            rewards[first:last] = core.uav_rewards(reward).reshape(-1)
            if done[0]:  # the copies of a group share the episode length
                dones[first:last] = True
                ended.append(g)
        obs = self._observe()
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for g in ended:
            size, copies = self.groups[g]
            for c, metrics in enumerate(self.cores[g].metrics_of(np.arange(copies))):
                for s in range(self._group_slots[g] + c * size, self._group_slots[g] + (c + 1) * size):
                    terminal = {k: v[s].copy() for k, v in obs.items()} if self._dict else obs[s].copy()
                    infos[s] = {**metrics, "terminal_observation": terminal, "TimeLimit.truncated": True}
            self.cores[g] = self._new_episode(g)
        if ended:
            obs = self._observe()
        return obs, rewards, dones, infos

    def _observe(self):
        parts = [core.observe() for core in self.cores]
        if self._dict:
            return {k: np.concatenate([p[k].reshape(-1, p[k].shape[-1]) for p in parts]) for k in parts[0]}
        return np.concatenate([p.reshape(-1, p.shape[-1]) for p in parts])

    def action_masks(self) -> np.ndarray:
        """(num_envs, 9): each slot's moves that do not end within ``d_safe`` of a known obstacle."""
        return np.concatenate([core.action_masks().reshape(-1, 9) for core in self.cores])

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """``config`` is the scenario values with their ranges (what a model records), for every slot."""
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"{type(self).__name__} attributes are read-only (tried to set {attr_name!r}).")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        if method_name == "action_masks":
            masks = self.action_masks()
            return [masks[s] for s in self._get_indices(indices)]
        raise AttributeError(f"{type(self).__name__} has no per-slot method {method_name!r}; allowed: action_masks.")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        return [None] * self.num_envs
