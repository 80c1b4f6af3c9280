"""A replay buffer of joint (team) transitions for off-policy multi-agent learners.

The parameter-shared VecEnv gives one slot per UAV, the UAVs of an env copy in consecutive slots. A joint
learner (QMIX's mixer, MADDPG's centralized critic) needs each copy's transition as one sample: the
observations and actions of all its UAVs, the team reward and the global state. ``add`` takes SB3's
per-slot arrays (as ``OffPolicyAlgorithm._store_transition`` passes them) and regroups them per copy.

Written here rather than on SB3's ``ReplayBuffer``: that one stores transitions per slot and keeps a
second full copy of every observation for ``next_obs`` (its ``optimize_memory_usage`` shares them, but loses
the terminal observation of a time-limit end, which every METS episode has). This one shares them too, and
keeps the terminal observations (one per episode) apart. One joint transition of the default scenario
costs about 4 × (3 × 490 + 7 × 400) bytes ≈ 17 kB with the state, 6 kB without.

Pickled (``save_replay_buffer``), a buffer that is not yet full holds only its filled rows: the arrays are
allocated at full size again when it is loaded, so a replay saved after a short run is as small as what it
holds and resumes as if it had never left memory.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import BaseBuffer

__all__ = ["JointReplayBuffer", "JointSamples"]


class JointSamples(NamedTuple):
    """A batch of N joint transitions of U UAVs each."""

    observations: th.Tensor  # (N, U, obs_size)
    actions: th.Tensor  # (N, U) int64
    next_observations: th.Tensor  # (N, U, obs_size)
    rewards: th.Tensor  # (N,) the team reward
    dones: th.Tensor  # (N,) 1 where the episode terminated (not on a time-limit end)
    states: th.Tensor | None  # (N, C, H, W): slot 0's agent-specific state image (None without states)
    next_states: th.Tensor | None


class JointReplayBuffer(BaseBuffer):
    """Joint transitions of ``n_envs // n_agents`` env copies, regrouped from a parameter-shared VecEnv.

    :param buffer_size: joint transitions kept (over all copies; the oldest are overwritten)
    :param observation_space: the VecEnv's slot observation space: a flat Box, or Dict {"obs", "state"}
    :param action_space: Discrete
    :param n_envs: VecEnv slots
    :param n_agents: UAVs per env copy (consecutive slots)
    :param store_state: keep the global state (needs a Dict observation space with "state")
    :param handle_timeout_termination: a time-limit end is not a termination (bootstrap from its next state)
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        n_agents: int = 1,
        store_state: bool = True,
        handle_timeout_termination: bool = True,
    ) -> None:
        if n_agents < 1 or n_envs % n_agents:
            raise ValueError(f"n_agents={n_agents} must divide the n_envs={n_envs} VecEnv slots.")
        is_dict = isinstance(observation_space, spaces.Dict)
        if store_state and not (is_dict and "state" in observation_space.spaces):
            raise ValueError(
                "A joint learner that reads the global state needs Dict observations with a 'state' entry "
                "(make the env with obs_type='dict')."
            )
        self.n_copies = n_envs // n_agents
        super().__init__(buffer_size, observation_space, action_space, device, n_envs=self.n_copies)
        self.buffer_size = max(buffer_size // self.n_copies, 2)  # rows of one joint transition per copy
        self.n_slots, self.n_agents = n_envs, n_agents
        self.is_dict, self.store_state = is_dict, store_state
        self.handle_timeout_termination = handle_timeout_termination
        obs_space = observation_space["obs"] if is_dict else observation_space
        T, B, U = self.buffer_size, self.n_copies, n_agents
        # next_obs of (t, b) is obs[t + 1, b], except at episode ends (kept in self._terminal)
        self.obs = np.zeros((T, B, U, *obs_space.shape), dtype=np.float32)
        self.states = np.zeros((T, B, *observation_space["state"].shape), dtype=np.float32) if store_state else None
        self.actions = np.zeros((T, B, U), dtype=np.int64)
        self.rewards = np.zeros((T, B), dtype=np.float32)
        self.dones = np.zeros((T, B), dtype=np.float32)  # raw VecEnv dones (time-limit ends too)
        self.timeouts = np.zeros((T, B), dtype=np.float32)
        self._terminal: dict[tuple[int, int], tuple[np.ndarray, np.ndarray | None]] = {}

    _ROW_ARRAYS = ("obs", "states", "actions", "rewards", "dones", "timeouts")

    def __getstate__(self) -> dict[str, Any]:
        """The pickled state: of a buffer not yet full, the filled rows only (row ``pos`` holds the last next obs)."""
        state = self.__dict__.copy()
        if not self.full:
            rows = min(self.pos + 1, self.buffer_size)
            for name in self._ROW_ARRAYS:
                if state[name] is not None:
                    state[name] = state[name][:rows].copy()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickle, allocating the unfilled rows again (zeros, as a new buffer has them)."""
        self.__dict__.update(state)
        for name in self._ROW_ARRAYS:
            array = getattr(self, name)
            if array is not None and array.shape[0] < self.buffer_size:
                whole = np.zeros((self.buffer_size, *array.shape[1:]), dtype=array.dtype)
                whole[: array.shape[0]] = array
                setattr(self, name, whole)

    def _split(self, obs: Any) -> tuple[np.ndarray, np.ndarray | None]:
        """Per-slot observations -> ((B, U, obs_size), (B, C, H, W) or None): slot groups of U, state of slot 0."""
        flat = obs["obs"] if self.is_dict else obs
        grouped = np.asarray(flat, dtype=np.float32).reshape(self.n_copies, self.n_agents, -1)
        state = np.asarray(obs["state"], dtype=np.float32)[:: self.n_agents] if self.store_state else None
        return grouped, state

    def add(
        self,
        obs: Any,
        next_obs: Any,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store one VecEnv step (every slot), regrouped into one joint transition per env copy."""
        U, pos, T = self.n_agents, self.pos, self.buffer_size
        o, s = self._split(obs)
        n_o, n_s = self._split(next_obs)
        for b in range(self.n_copies):
            self._terminal.pop((pos, b), None)
        self.obs[pos] = o
        self.obs[(pos + 1) % T] = n_o  # overwritten by the next add with the same values, unless an episode ended
        if s is not None:
            self.states[pos] = s
            self.states[(pos + 1) % T] = n_s
        self.actions[pos] = np.asarray(action).reshape(self.n_copies, U)
        self.rewards[pos] = np.asarray(reward, dtype=np.float32)[::U]
        done = np.asarray(done, dtype=np.float32)[::U]
        self.dones[pos] = done
        if self.handle_timeout_termination:
            self.timeouts[pos] = [float(infos[b * U].get("TimeLimit.truncated", False)) for b in range(self.n_copies)]
        for b in np.flatnonzero(done):
            self._terminal[(pos, b)] = (n_o[b].copy(), None if n_s is None else n_s[b].copy())
        self.pos = (pos + 1) % T
        if self.pos == 0:
            self.full = True

    def sample(self, batch_size: int, env=None) -> JointSamples:
        """``batch_size`` joint transitions, uniformly (each time step and copy alike)."""
        T = self.buffer_size
        if self.full:  # row pos holds the next obs of row pos - 1, not a transition of its own
            t = (np.random.randint(1, T, size=batch_size) + self.pos) % T
        else:
            if self.pos < 1:
                raise ValueError("The replay buffer is empty: add transitions before sampling.")
            t = np.random.randint(0, self.pos, size=batch_size)
        b = np.random.randint(0, self.n_copies, size=batch_size)
        return self._get_samples((t, b))

    def _get_samples(self, batch_inds, env=None) -> JointSamples:
        t, b = batch_inds
        t1 = (t + 1) % self.buffer_size
        next_obs = self.obs[t1, b]
        next_states = None if self.states is None else self.states[t1, b]
        for i in np.flatnonzero(self.dones[t, b]):
            n_o, n_s = self._terminal[(int(t[i]), int(b[i]))]
            next_obs[i] = n_o
            if next_states is not None:
                next_states[i] = n_s
        dones = self.dones[t, b] * (1.0 - self.timeouts[t, b])

        def to(array: np.ndarray) -> th.Tensor:
            # every array here is a fresh gather (fancy indexing copies), so the tensor may share its memory:
            # SB3's default copy would cost half of a sample (about 1.7 ms of 3.2 per batch of 256 with states)
            return self.to_torch(array, copy=False)

        return JointSamples(
            observations=to(self.obs[t, b]),
            actions=to(self.actions[t, b]),
            next_observations=to(next_obs),
            rewards=to(self.rewards[t, b]),
            dones=to(dones),
            states=None if self.states is None else to(self.states[t, b]),
            next_states=None if next_states is None else to(next_states),
        )
