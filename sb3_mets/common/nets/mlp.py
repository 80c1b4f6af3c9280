"""The MLP builder the learners share, on SB3's ``create_mlp``, and the state encoder built with it."""

from __future__ import annotations

from stable_baselines3.common.torch_layers import create_mlp
from torch import nn

__all__ = ["mlp", "StateEncoder"]


def mlp(
    in_dim: int,
    net_arch: list[int],
    out_dim: int | None,
    normalize_input: bool = False,
    activation_fn: type[nn.Module] = nn.ReLU,
) -> nn.Sequential:
    """[LayerNorm] -> (Linear -> activation) per hidden size -> [Linear(out_dim)]: SB3's ``create_mlp`` behind
    an optional LayerNorm of the input. ``out_dim=None``: no output layer (the last hidden layer's
    activations are the output, of size ``net_arch[-1]``)."""
    layers: list[nn.Module] = [nn.LayerNorm(in_dim)] if normalize_input else []
    layers += create_mlp(in_dim, -1 if out_dim is None else out_dim, list(net_arch), activation_fn)
    return nn.Sequential(*layers)


class StateEncoder(nn.Sequential):
    """The team's global state image (C, H, W), flattened, normalized, to ``out_dim`` features (ReLU)."""

    def __init__(self, state_shape: tuple[int, ...], out_dim: int = 64) -> None:
        size = 1
        for d in state_shape:
            size *= int(d)
        super().__init__(nn.Flatten(start_dim=-len(state_shape)), *mlp(size, [out_dim], None, normalize_input=True))
        self.out_dim = out_dim
