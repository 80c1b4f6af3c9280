"""A rollout buffer for on-policy learners with a recurrent centralized critic.

SB3's ``DictRolloutBuffer`` keeps the observations, GAE and returns; this adds the critic's normalized
values and its recurrent state at chunk starts, and serves minibatches of whole chunks of Y steps
(Algorithm 1, line 15) for back-propagation through time from the stored state.

Written on SB3's buffer rather than sb3-contrib's ``RecurrentDictRolloutBuffer``: that one stores two
LSTM states (actor and critic) shaped (layers, envs, hidden) at every step and pads variable sequences;
a ConvLSTM state is a stack of images, needed only at chunk starts, so storing every step would cost Y
times the memory, and fixed chunks with in-chunk resets (the episode-start mask) need no padding.
"""

from __future__ import annotations

from collections.abc import Generator
from typing import NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictRolloutBuffer

__all__ = ["ChunkedDictRolloutBuffer", "ChunkSamples"]


class ChunkSamples(NamedTuple):
    """A minibatch, time-major, of T steps (the chunk length, 1 for single steps) of N units; a unit is a critic's
    G slots (the G UAVs of an env copy with a team critic, else one UAV).

    The actor's fields hold one entry per UAV, (T, N, G, ...); the critic's one per critic, (T, N, ...): each
    critic reads its state image and is trained on its returns (with a team critic the team's: the UAVs of a
    copy share the reward, Eq. 10, so their returns and values are the same).
    """

    # the actor's: one per UAV, (T, N, G, ...)
    obs: th.Tensor  # the UAV's own flat observation
    actions: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor
    # the critic's: one per critic, (T, N, ...)
    states: th.Tensor  # the critic's state image (the team state with a team critic)
    old_values_norm: th.Tensor
    returns: th.Tensor
    episode_starts: th.Tensor
    critic_states: th.Tensor | None  # (N, ...) the recurrent critic's state before each chunk's first step
    # the actor's, when the buffer keeps an "action_mask" observation (MAPPO's mask_known_obstacles): (T, N, G, 9)
    action_masks: th.Tensor | None = None


class ChunkedDictRolloutBuffer(DictRolloutBuffer):
    """DictRolloutBuffer with normalized values, chunk-start critic states and chunk minibatches.

    :param chunk_length: Y, steps per chunk; ``buffer_size`` must be a multiple of it
    :param critic_state_shape: per-sample shape of the critic state, or None for a feed-forward critic
    :param group_size: G, consecutive slots that share one critic (and one critic state); ``n_envs`` must be
        a multiple of it. The buffer keeps, and minibatches carry, one ``"state"`` image per group (``add``
        takes them so: ``n_envs // G`` images, of the shape ``observation_space["state"]`` gives).
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        gae_lambda: float = 1,
        gamma: float = 0.99,
        n_envs: int = 1,
        chunk_length: int = 10,
        critic_state_shape: tuple[int, ...] | None = None,
        group_size: int = 1,
    ) -> None:
        if group_size < 1 or n_envs % group_size:
            raise ValueError(f"n_envs={n_envs} is not a multiple of group_size={group_size}.")
        self.group_size = group_size
        if chunk_length < 1 or buffer_size % chunk_length:
            raise ValueError(
                f"n_steps={buffer_size} and chunk_length={chunk_length} are invalid; allowed: n_steps a multiple of "
                "chunk_length >= 1."
            )
        self.chunk_length = chunk_length
        self.critic_state_shape = critic_state_shape
        super().__init__(buffer_size, observation_space, action_space, device, gae_lambda, gamma, n_envs)

    def reset(self) -> None:
        super().reset()
        # the critic's state images: one per group (a third of the memory with 3 UAVs sharing a team critic)
        state = self.observations["state"]
        self.observations["state"] = np.zeros((state.shape[0], self.n_envs // self.group_size, *state.shape[2:]), state.dtype)
        self.values_norm = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        n_chunks = self.buffer_size // self.chunk_length
        self.critic_states = (
            None
            if self.critic_state_shape is None
            else np.zeros((n_chunks, self.n_envs // self.group_size, *self.critic_state_shape), dtype=np.float32)
        )

    def add(self, obs, action, reward, episode_start, value, log_prob, value_norm=None) -> None:  # type: ignore[override]
        """SB3's ``add`` for these spaces (Box observations, Discrete actions), writing into the arrays without
        its intermediate copies; ``obs["state"]`` holds one image per group."""
        pos = self.pos
        if value_norm is not None:
            self.values_norm[pos] = value_norm.detach().cpu().numpy().reshape(self.n_envs)
        for key, store in self.observations.items():
            store[pos] = obs[key]
        self.actions[pos] = action.reshape(self.n_envs, self.action_dim)
        self.rewards[pos] = reward
        self.episode_starts[pos] = episode_start
        self.values[pos] = value.detach().cpu().numpy().reshape(self.n_envs)
        self.log_probs[pos] = log_prob.detach().cpu().numpy().reshape(self.n_envs)
        self.pos += 1
        if self.pos == self.buffer_size:
            self.full = True

    def to_torch(self, array: np.ndarray, copy: bool = False) -> th.Tensor:
        """Without SB3's second copy: every array served here is a fresh gather from the buffer."""
        return th.tensor(array, device=self.device) if copy else th.as_tensor(array, device=self.device)

    def store_critic_state(self, state: th.Tensor | None) -> None:
        """Keep the critic state before the current step, when that step starts a chunk."""
        if self.critic_states is not None and self.pos % self.chunk_length == 0:
            self.critic_states[self.pos // self.chunk_length] = state.detach().cpu().numpy()

    def normalize_advantages(self) -> None:
        """Normalize advantages over the whole buffer (official MAPPO), not per minibatch (SB3's PPO)."""
        self.advantages = (self.advantages - self.advantages.mean()) / (self.advantages.std() + 1e-5)

    def get_chunks(self, batch_size: int | None, chunked: bool) -> Generator[ChunkSamples, None, None]:
        """Shuffled minibatches of about ``batch_size`` agent-steps; whole chunks when ``chunked``, else single
        steps (T = 1). ``batch_size=None``: the whole buffer at once."""
        assert self.full, "the rollout buffer is not full"
        T, G = (self.chunk_length if chunked else 1), self.group_size
        n_groups = self.n_envs // G
        n_units = (self.buffer_size // T) * n_groups
        per_batch = n_units if batch_size is None else max(1, batch_size // (T * G))
        order = np.random.permutation(n_units)
        for start in range(0, n_units, per_batch):
            units = order[start : start + per_batch]
            k, group = np.divmod(units, n_groups)  # unit = chunk k of slot group `group`
            t = k[None, :] * T + np.arange(T)[:, None]  # (T, N) step indices
            slots = group[:, None] * G + np.arange(G)[None, :]  # (N, G) the group's slots
            t_slot, slot = np.broadcast_arrays(t[:, :, None], slots[None])  # (T, N, G)
            first = group * G  # (N,) the critic's per-slot fields are equal over its slots: read the first's
            yield ChunkSamples(
                obs=self.to_torch(self.observations["obs"][t_slot, slot]),
                actions=self.to_torch(self.actions[t_slot, slot]),
                old_log_prob=self.to_torch(self.log_probs[t_slot, slot]),
                advantages=self.to_torch(self.advantages[t_slot, slot]),
                states=self.to_torch(self.observations["state"][t, group]),
                old_values_norm=self.to_torch(self.values_norm[t, first]),
                returns=self.to_torch(self.returns[t, first]),
                episode_starts=self.to_torch(self.episode_starts[t, first]),
                critic_states=self.to_torch(self.critic_states[k, group])
                if chunked and self.critic_states is not None
                else None,
                action_masks=self.to_torch(self.observations["action_mask"][t_slot, slot])
                if "action_mask" in self.observations
                else None,
            )
