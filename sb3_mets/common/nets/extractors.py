"""Critic features extractors over the global state image (docs/environment.md, "Observation and state"): the
STEE network (§3.2.1) and a plain MLP. Both are SB3 ``BaseFeaturesExtractor`` classes, so they can be named in
``policy_kwargs`` (``critic_extractor_class``) and reused by other learners.

A recurrent extractor takes its state beside the observations: ``forward(obs, state, episode_starts)``
returns ``(features, new_state)``; ``initial_state(n)`` gives the zero state and ``state_shape`` its
per-sample shape (None for a feed-forward extractor).
"""

from __future__ import annotations

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_mets.common.nets.conv_lstm import ConvLSTM
from sb3_mets.common.nets.mlp import mlp
from sb3_mets.common.nets.noisy import NoisyLinear

__all__ = ["STEEExtractor", "StateMLPExtractor", "per_cell_linear", "avg_pool_matrix", "avg_pool_by_matmul"]


def per_cell_linear(images: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> th.Tensor:
    """``F.linear`` over every cell's channel vector of images (B, C, H, W): (B, C_out, H, W), the values of
    ``F.linear(images.permute(0, 2, 3, 1), weight, bias).permute(0, 3, 1, 2)``.

    Why: the permuted form leaves a channels-last result (and a channels-last gradient), which the STEE
    critic's ReLU, pooling and their backward passes (on full-resolution images, the critic's largest
    tensors) read through strides; one ``baddbmm`` over the flattened cells gives a contiguous image.
    """
    b, c, h, w = images.shape
    out = th.baddbmm(bias[:, None].expand(b, -1, h * w), weight.expand(b, -1, -1), images.reshape(b, c, h * w))
    return out.view(b, -1, h, w)


def avg_pool_matrix(size: int, pool: int) -> th.Tensor:
    """The matrix (size, ceil(size / pool)) of ``avg_pool1d(pool, ceil_mode=True)`` along one axis: column j holds
    the weights of window j, with the pooling's own divisor for a window cut by the border. Built by pooling
    the unit vectors, so it is that pooling's linear map."""
    return th.nn.functional.avg_pool1d(th.eye(size).unsqueeze(1), pool, ceil_mode=True).squeeze(1)


def avg_pool_by_matmul(images: th.Tensor, rows: th.Tensor, cols: th.Tensor) -> th.Tensor:
    """``nn.AvgPool2d(pool, ceil_mode=True)`` of images (B, C, H, W) as two matrix products, rowsᵀ · image · cols,
    with ``rows = avg_pool_matrix(H, pool)`` and ``cols = avg_pool_matrix(W, pool)``: the window mean is the
    mean over its rows of the mean over its columns (the divisor of a cut window, its cells inside, is the
    product of the two axes' counts); the pooling's values up to the order of the sums.

    Why: at the STEE critic's sizes (400 images of 8 × 20 × 20 per minibatch) the CPU pooling kernel's backward
    pass is among the critic's costliest operations; matrix products and their transposes cost a fraction.
    """
    return th.matmul(rows.t(), images @ cols)


class StateMLPExtractor(BaseFeaturesExtractor):
    """The MAPPO critic's body: feature normalization (LayerNorm) of the flattened state, then an MLP.

    :param observation_space: the state space: an image (C, N_x, N_y), or a vector (the ego critic's)
    :param net_arch: hidden layer sizes (Table 1's hidden size 64: [64, 64])
    """

    state_shape = None

    def __init__(self, observation_space: spaces.Box, net_arch: tuple[int, ...] | list[int] = (64, 64)) -> None:
        net_arch = list(net_arch)
        super().__init__(observation_space, features_dim=net_arch[-1])
        n_in = int(th.tensor(observation_space.shape).prod())
        self._state_dims = len(observation_space.shape)
        self.net = nn.Sequential(nn.Flatten(), *mlp(n_in, net_arch, None, normalize_input=True))

    def initial_state(self, n: int, device=None) -> None:
        return None

    def forward(self, observations: th.Tensor, state=None, episode_starts=None):
        """Features of (N, *state shape) (an image C, H, W or a vector), or of a sequence (T, N, *state shape) step
        by step; no state."""
        if observations.dim() == self._state_dims + 2:
            T, N = observations.shape[:2]
            return self.net(observations.flatten(0, 1)).reshape(T, N, -1), None
        return self.net(observations), None


class STEEExtractor(BaseFeaturesExtractor):
    """Spatio-Temporal Efficient Exploration network (§3.2.1, Fig. 4, Fig. 5).

    Feature normalization (LayerNorm over the state image) → a NoisyNet stage (factorised Gaussian
    ``NoisyLinear``, learnable μ and σ, σ0 = 0.5, applied to every cell's channel vector, so the image keeps
    its layout for the next stage) → [average pooling by ``pool``] → two or more ConvLSTM layers → a linear
    layer to ``features_dim``. The pooling is ours, for speed: the ConvLSTM dominates training cost, which
    falls with the square of ``pool`` (1 keeps the full resolution). The NoisyNet stage, the pooling and the
    pooling run through the helpers above (:func:`per_cell_linear`, :func:`avg_pool_by_matmul`: the same values at
    less cost), and the ConvLSTM unrolls at less cost (:meth:`~sb3_mets.common.nets.conv_lstm.ConvLSTM.forward`).

    The ConvLSTM state is carried step to step by the learner, zeroed at episode starts, and stored at
    chunk starts so that training runs back-propagation through time on chunks of Y steps (Algorithm 1,
    line 15).

    :param observation_space: the state space: an image (C, N_x, N_y), or a vector (the ego critic's)
    :param noisy_channels: output channels of the noisy stage
    :param hidden_channels: channels of each ConvLSTM layer (two or more layers)
    :param kernel_size: ConvLSTM gate kernel size
    :param sigma0: NoisyNet's σ0
    :param pool: spatial average-pooling factor before the ConvLSTM (1: none)
    :param features_dim: size of the output features (the value head's input)
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        noisy_channels: int = 8,
        hidden_channels: tuple[int, ...] | list[int] = (8, 8),
        kernel_size: int = 3,
        sigma0: float = 0.5,
        pool: int = 2,
        features_dim: int = 64,
    ) -> None:
        super().__init__(observation_space, features_dim=features_dim)
        if len(hidden_channels) < 2:
            raise ValueError(f"hidden_channels={list(hidden_channels)} is invalid; allowed: two or more ConvLSTM layers.")
        if pool < 1:
            raise ValueError(f"pool={pool} is invalid; allowed: an integer >= 1.")
        c, h, w = observation_space.shape
        self.norm = nn.LayerNorm([c, h, w])
        self.noisy = NoisyLinear(c, noisy_channels, sigma0=sigma0)
        self.height, self.width = -(-h // pool), -(-w // pool)  # the ConvLSTM's image size
        # nn.AvgPool2d(pool, ceil_mode=True) as two matrices (see avg_pool_by_matmul); not saved: made from the sizes
        self.register_buffer("pool_rows", avg_pool_matrix(h, pool) if pool > 1 else None, persistent=False)
        self.register_buffer("pool_cols", avg_pool_matrix(w, pool) if pool > 1 else None, persistent=False)
        self.conv_lstm = ConvLSTM(noisy_channels, hidden_channels, kernel_size)
        self.head = nn.Sequential(
            nn.Flatten(), nn.Linear(self.conv_lstm.hidden * self.height * self.width, features_dim), nn.ReLU()
        )

    @property
    def state_shape(self) -> tuple[int, ...]:
        return self.conv_lstm.state_shape(self.height, self.width)

    def initial_state(self, n: int, device=None) -> th.Tensor:
        return self.conv_lstm.initial_state(n, self.height, self.width, device=device)

    def forward(self, observations: th.Tensor, state: th.Tensor, episode_starts: th.Tensor):
        """``observations`` (N, C, H, W) for one step or (T, N, C, H, W) for a sequence; ``state`` (N, ...);
        ``episode_starts`` (N,) or (T, N). Returns features (N, F) or (T, N, F), and the new state."""
        single = observations.dim() == 4
        if single:
            observations, episode_starts = observations.unsqueeze(0), episode_starts.unsqueeze(0)
        T, N = observations.shape[:2]
        x = self.norm(observations.flatten(0, 1))
        x = th.relu(per_cell_linear(x, *self.noisy.weight_bias()))  # NoisyLinear over each cell's channels
        if self.pool_rows is not None:
            x = avg_pool_by_matmul(x, self.pool_rows, self.pool_cols)
        x = x.reshape(T, N, -1, self.height, self.width)
        out, state = self.conv_lstm(x, state, episode_starts)
        features = self.head(out.flatten(0, 1)).reshape(T, N, -1)
        return (features[0] if single else features), state
