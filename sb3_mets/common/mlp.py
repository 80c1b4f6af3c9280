"""Small networks the learners share."""

from __future__ import annotations

from torch import nn

__all__ = ["mlp", "StateEncoder"]


def mlp(in_dim: int, net_arch: list[int], out_dim: int, normalize_input: bool = False) -> nn.Sequential:
    """[LayerNorm] -> (Linear -> ReLU) per hidden size -> Linear(out_dim)."""
    layers: list[nn.Module] = [nn.LayerNorm(in_dim)] if normalize_input else []
    last = in_dim
    for size in net_arch:
        layers += [nn.Linear(last, size), nn.ReLU()]
        last = size
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


class StateEncoder(nn.Sequential):
    """The team's global state image (C, H, W), flattened, normalized, to ``out_dim`` features (ReLU)."""

    def __init__(self, state_shape: tuple[int, ...], out_dim: int = 64) -> None:
        size = 1
        for d in state_shape:
            size *= int(d)
        super().__init__(nn.Flatten(start_dim=-len(state_shape)), nn.LayerNorm(size), nn.Linear(size, out_dim), nn.ReLU())
        self.out_dim = out_dim
