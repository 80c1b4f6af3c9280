"""A convolutional actor body over the UAV's flat observation: the MLP actor (docs/environment.md, "Learners")
beside convolutional features of the LSFV window (D_t of Eq. 9). Ours, not the paper's: ``ets_mappo_conv``
(docs/algorithms.md).

Why: a collision is an obstacle within ``d_safe`` of the cell a move ends on, a local pattern of the window
(the obstacle's −1 entries around the move's cell). A convolution sees that pattern at every offset with one
set of weights; the plain actor's MLP must learn it from the flat vector once per move and per offset, and the
learned policies keep flying into those cells (docs/findings.md, "Why the learners collide").
"""

from __future__ import annotations

import torch as th
from torch import nn

from sb3_mets.common.nets.mlp import mlp
from sb3_mets.envs.layout import ObservationLayout

__all__ = ["LSFVConvActorNet", "lsfv_window"]


def lsfv_window(config) -> tuple[int, int]:
    """(start, side) of the LSFV window in a METS env's flat observation (``ObservationLayout``)."""
    part = ObservationLayout.of(config).slices()["lsfv"]
    return part.start, int(config.lsfv_size)


class LSFVConvActorNet(nn.Module):
    """Flat observation (N, obs_dim) -> latent (N, net_arch[-1]): an MLP on [the normalized observation, the
    LSFV window's convolutional features].

    The window (side × side, dx-major) enters as two planes: the cells that block (known obstacles and off the
    map, the window's −1 entries) and H(b) of the others; then two 3 × 3 convolutions ("same" padding) with
    ReLU, flattened.

    :param obs_dim: size of the flat observation
    :param window: (start, side) of the LSFV in it (:func:`lsfv_window`)
    :param channels: channels of both convolutions
    :param net_arch: the MLP's hidden sizes
    :param activation_fn: its activation
    :param feature_norm: LayerNorm on the flat observation (as the plain actor's)
    """

    def __init__(
        self,
        obs_dim: int,
        window: tuple[int, int],
        channels: int = 8,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        feature_norm: bool = True,
    ) -> None:
        super().__init__()
        start, side = (int(v) for v in window)
        if channels < 1 or side < 1 or start < 0 or start + side * side > obs_dim:
            raise ValueError(
                f"lsfv_conv_channels={channels}, lsfv_window={tuple(window)} are invalid for an observation of "
                f"{obs_dim} floats; allowed: channels >= 1 and a window (start, side) inside the observation."
            )
        self.start, self.side = start, side
        self.norm = nn.LayerNorm(obs_dim) if feature_norm else nn.Identity()
        self.conv = nn.Sequential(
            nn.Conv2d(2, channels, 3, padding=1), nn.ReLU(), nn.Conv2d(channels, channels, 3, padding=1), nn.ReLU()
        )
        self.mlp = mlp(obs_dim + channels * side * side, list(net_arch or [64, 64]), None, activation_fn=activation_fn)

    def window_planes(self, obs: th.Tensor) -> th.Tensor:
        """(N, 2, side, side): where the window blocks (its −1 entries), and its H(b) elsewhere (0 where it blocks)."""
        window = obs[:, self.start : self.start + self.side * self.side].reshape(-1, 1, self.side, self.side)
        return th.cat([(window < -0.5).float(), window.clamp(min=0.0)], dim=1)

    def forward(self, obs: th.Tensor) -> th.Tensor:
        features = self.conv(self.window_planes(obs)).flatten(1)
        return self.mlp(th.cat([self.norm(obs), features], dim=1))
