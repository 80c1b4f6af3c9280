"""The SB3 bridge: METS-v1 as a parameter-shared SB3 VecEnv, one slot per UAV.

:func:`build_vec_env` builds it natively (:class:`~sb3_mets.envs.native_vec_env.METSVecEnv`, the default,
all copies in one batched core) or with SuperSuit (``vec_env="supersuit"``: one PettingZoo env per copy);
both give the same slots, seeds, observations, rewards, dones and infos.

SuperSuit 3.11's SB3 wrapper has two faults that :class:`SuperSuitVecEnv` repairs:

- it has no ``seed()``, so ``PPO(..., seed=s)`` (which calls ``env.seed(s)``) and ``reset(seed=...)`` raise
  AttributeError; here ``seed(s)`` makes the next reset give copy i the seed ``s + i``, as SB3's own
  VecEnvs do;
- it reports the time-limit end as a plain ``done``; here a truncated (not terminated) slot gets
  ``info["TimeLimit.truncated"] = True`` beside ``terminal_observation``, so SB3 bootstraps its value.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import supersuit as ss
from stable_baselines3.common.vec_env import VecMonitor
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

from sb3_mets.envs.config import METSConfig, with_required
from sb3_mets.envs.core import METRIC_KEYS, check_actions
from sb3_mets.envs.mets_v1 import METSParallelEnv

__all__ = ["build_vec_env", "SuperSuitVecEnv", "METSVecMonitor", "VEC_ENV_KINDS", "team_starts", "vec_env_slots"]

#: the ways to build the VecEnv
VEC_ENV_KINDS = ("native", "supersuit")


class SuperSuitVecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 VecEnv with a working ``seed()`` and truncation reported as SB3 expects."""

    def __init__(self, venv) -> None:
        super().__init__(venv)
        self._pending_seed: int | None = None
        self._seeds = [None] * self.num_envs
        self._options = [{} for _ in range(self.num_envs)]

    def seed(self, seed: int | None = None):
        """Seed the next reset: env copy i gets ``seed + i`` (its UAV slots share it)."""
        self._pending_seed = None if seed is None else int(seed)
        return [seed] * self.num_envs

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.seed(seed)
        seed, self._pending_seed = self._pending_seed, None
        if options is None and any(self._options):
            options = self._options[0]
        self._options = [{} for _ in range(self.num_envs)]
        observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
        return observations

    def step_async(self, actions) -> None:
        """Checked as the native VecEnv checks them (SuperSuit's own errors name no allowed values)."""
        a = np.asarray(actions)
        a = check_actions(a.reshape(-1) if a.shape == (self.num_envs, 1) else a, (self.num_envs,), "(one per slot)")
        self.venv.step_async(a)

    def step_wait(self):
        observations, rewards, terminations, truncations, infos = self.venv.step_wait()
        terminations = np.asarray(terminations, dtype=bool)
        truncations = np.asarray(truncations, dtype=bool)
        dones = terminations | truncations
        for i in np.flatnonzero(dones):
            infos[i]["TimeLimit.truncated"] = bool(truncations[i] and not terminations[i])
        return observations, rewards, dones, infos

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        if method_name == "action_masks":  # one row per slot, as the native VecEnv gives them
            masks = self.action_masks()
            return [masks[s] for s in (range(self.num_envs) if indices is None else np.atleast_1d(indices))]
        return super().env_method(method_name, *method_args, indices=indices, **method_kwargs)

    def action_masks(self) -> np.ndarray:
        """(num_envs, 9): each slot's moves that do not end within ``d_safe`` of a known obstacle."""
        return np.concatenate([venv.par_env.action_masks() for venv in self.venv.vec_envs])

    def getattr_recursive(self, name: str):
        """SuperSuit's wrapper finds none of its own attributes for the wrappers above it (SB3's
        ``VecEnvWrapper.__getattr__`` asks here): this one's methods first."""
        if hasattr(type(self), name):
            return getattr(self, name)
        return super().getattr_recursive(name)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        if attr_name == "render_mode":
            return [self.render_mode] * self.num_envs
        values = [getattr(venv.par_env, attr_name) for venv in self.venv.vec_envs for _ in range(venv.num_envs)]
        return values if indices is None else [values[i] for i in np.atleast_1d(indices)]


class METSVecMonitor(VecMonitor):
    """SB3's VecMonitor with the METS episode metrics (docs/environment.md, "Reward and metrics") in every ``info["episode"]``.

    Each UAV slot gets the ``episode`` info (``r`` is the team's return, also where ``own_split``: the UAVs
    get their shares of the reward, ``reward_split`` "own"), so SB3's logger and tools work
    unchanged; the monitor CSV gets one row per env copy's episode, not one per UAV. Its ``l`` counts the
    episode's agent-steps (the team's length × UAVs, ``length`` is the team's), so that the cumulative sum of
    ``l`` is the timestep count, in the unit of ``-n`` and of ``evaluations.npz``, as the RL Zoo's plots read it.
    """

    def __init__(
        self, venv, n_agents: int, filename: str | None = None, append: bool = False, own_split: bool = False
    ) -> None:
        from stable_baselines3.common.monitor import ResultsWriter

        super().__init__(venv, filename=None, info_keywords=METRIC_KEYS)
        self.n_agents = n_agents
        self._starts = team_starts(venv, n_agents)
        self._sizes = np.diff(np.append(self._starts, venv.num_envs))
        self._own_split = own_split
        self._writer = None
        if filename is not None:  # ``append``: continue the file of an interrupted run instead of replacing it
            header = {"t_start": self.t_start, "env_id": "METS-v1"}
            self._writer = ResultsWriter(filename, header=header, extra_keys=METRIC_KEYS, override_existing=not append)

    def reset(self, seed: int | None = None, options: dict | None = None):
        """SB3's reset, also taking ``seed`` (copy i gets ``seed + i``) as Gymnasium-style callers pass it."""
        if seed is not None:
            self.venv.seed(seed)
        if options is not None:
            self.venv.set_options(options)
        return super().reset()

    def step_wait(self):
        obs, rewards, dones, infos = super().step_wait()
        if self._own_split:  # a UAV's rewards sum to its shares: ``r`` stays the team's return
            for i in np.flatnonzero(dones):
                infos[i]["episode"]["r"] = round(float(infos[i]["episode_reward"]), 6)
        if self._writer is not None:
            for team in np.flatnonzero(dones[self._starts]):
                i = self._starts[team]
                self._writer.write_row({**infos[i]["episode"], "l": infos[i]["episode"]["l"] * int(self._sizes[team])})
        return obs, rewards, dones, infos

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
        return super().close()


def team_starts(venv, n_agents: int | None = None) -> np.ndarray:
    """The first slot of each team (env copy) of a METS VecEnv: ``venv.team_starts`` where it has them (the
    mixed VecEnv's teams differ in size), else every ``n_agents``-th slot (``n_agents``: the UAVs per copy,
    read from ``venv.mets_config`` when None)."""
    starts = getattr(venv, "team_starts", None)
    if starts is not None:
        return np.asarray(starts)
    if n_agents is None:
        n_agents = venv.mets_config.n_uavs
    return np.arange(0, venv.num_envs, n_agents)


def vec_env_slots(config: METSConfig, n_copies: int) -> int:
    """The slots (UAVs) of a METS VecEnv of ``n_copies`` copies of ``config``: one team per copy, of ``n_uavs``
    or, with ``scenario_ranges``, of the sizes the ranges give the copies."""
    if config.scenario_ranges is None:
        return n_copies * config.n_uavs
    from sb3_mets.envs.scenarios import ScenarioRanges

    return sum(ScenarioRanges.of(config.scenario_ranges).team_sizes(n_copies))


def build_vec_env(
    n_copies: int = 1,
    seed: int | None = None,
    monitor: bool = True,
    monitor_dir: str | None = None,
    config: METSConfig | None = None,
    vec_env: str = "native",
    render_mode: str | None = None,
    monitor_append: bool = False,
    required: dict[str, Any] | None = None,
    required_by: str = "the learner",
    **kwargs: Any,
):
    """A parameter-shared SB3 VecEnv of ``n_copies`` METS-v1 envs: ``n_copies * n_uavs`` slots, the UAVs of a
    copy in consecutive slots.

    :param n_copies: env copies
    :param seed: seed of the first reset (copy i gets ``seed + i``); ``None`` for fresh entropy
    :param monitor: wrap in :class:`METSVecMonitor` (``episode`` infos with the METS metrics)
    :param monitor_dir: folder for the monitor CSV (``monitor.csv``), or None for none
    :param config: a :class:`METSConfig`, or give its values as keyword arguments
    :param vec_env: ``"native"`` (:class:`METSVecEnv`, one batched core) or ``"supersuit"``
    :param render_mode: None or ``"rgb_array"``
    :param monitor_append: append to an existing ``monitor.csv`` (a resumed run) instead of replacing it
    :param required: env values a learner reads (its ``env_reads``), set over the others; a value given that
        contradicts one raises ValueError naming ``required_by``. ``sb3_mets.make_vec_env(n, algo=NAME)`` gives
        a registered algorithm's
    """
    if not isinstance(n_copies, (int, np.integer)) or n_copies < 1:
        raise ValueError(f"n_copies={n_copies!r} is invalid; allowed: an integer >= 1.")
    if vec_env not in VEC_ENV_KINDS:
        raise ValueError(f"vec_env={vec_env!r} is invalid; allowed: {', '.join(repr(k) for k in VEC_ENV_KINDS)}.")
    given = config.to_dict() if config is not None else kwargs
    if required:  # before the values are checked together (scenario_ranges need the ego observation)
        config = METSConfig.from_kwargs(**with_required(given, required, required_by))
    elif config is None:
        config = METSConfig.from_kwargs(**kwargs)
    if config.scenario_ranges is not None:  # a scenario drawn per episode (docs/environment.md, "Scenario ranges")
        from sb3_mets.envs.mixed_vec_env import METSMixedVecEnv

        if vec_env != "native" or render_mode is not None:
            raise ValueError(
                "scenario_ranges are drawn by the native VecEnv only, without rendering; allowed: vec_env='native'."
            )
        venv = METSMixedVecEnv(int(n_copies), config)
    elif vec_env == "native":
        from sb3_mets.envs.native_vec_env import METSVecEnv

        venv = METSVecEnv(int(n_copies), config=config, render_mode=render_mode)
    else:
        par_env = METSParallelEnv(config=config, render_mode=render_mode)
        venv = ss.pettingzoo_env_to_vec_env_v1(par_env)
        venv = ss.concat_vec_envs_v1(venv, int(n_copies), num_cpus=0, base_class="gymnasium")
        venv = SuperSuitVecEnv(venv)
        venv.team_starts = np.arange(0, venv.num_envs, config.n_uavs)
    if monitor:
        filename = None
        if monitor_dir is not None:
            os.makedirs(monitor_dir, exist_ok=True)
            filename = os.path.join(monitor_dir, "monitor.csv")
        venv = METSVecMonitor(
            venv, n_agents=config.n_uavs, filename=filename, append=monitor_append, own_split=config.reward_split == "own"
        )
    if seed is not None:
        venv.seed(seed)
    venv.mets_config = config
    return venv
