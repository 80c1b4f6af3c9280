"""Small networks the learners share."""

from __future__ import annotations

import torch as th
import torch.nn.functional as F
from torch import nn

__all__ = ["mlp", "StateEncoder", "run_layers"]


def mlp(in_dim: int, net_arch: list[int], out_dim: int, normalize_input: bool = False) -> nn.Sequential:
    """[LayerNorm] -> (Linear -> ReLU) per hidden size -> Linear(out_dim)."""
    layers: list[nn.Module] = [nn.LayerNorm(in_dim)] if normalize_input else []
    last = in_dim
    for size in net_arch:
        layers += [nn.Linear(last, size), nn.ReLU()]
        last = size
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


def run_layers(layers, x: th.Tensor) -> th.Tensor:
    """``layers(x)`` for a module, or a tuple or (nested) ``nn.Sequential`` of modules applied in turn.

    In ``torch.inference_mode`` (acting during rollouts: one small batch per VecEnv step) it calls the
    functional forms of Linear, LayerNorm, ReLU, Flatten and Identity directly, which is what their
    ``forward`` calls (the same values to the bit), and any other module as usual: the Python cost of
    ``Module.__call__`` and Sequential's loop (≈ 5 µs a layer once an env step has evicted the caches) is a
    third of the MLP actor's and critic's time there. Forward hooks on those layers are not run in that
    mode. Elsewhere (training, with autograd) it calls the modules.
    """
    if th.is_inference_mode_enabled():
        return _run_functional(layers, x)
    for layer in layers if type(layers) is tuple else (layers,):
        x = layer(x)
    return x


def _run_functional(layers, x: th.Tensor) -> th.Tensor:
    kind = type(layers)
    if kind is nn.Sequential or kind is tuple:
        for layer in layers:
            x = _run_functional(layer, x)
        return x
    if kind is nn.Linear:
        return F.linear(x, layers.weight, layers.bias)
    if kind is nn.ReLU:
        return th.relu(x)
    if kind is nn.LayerNorm:
        return F.layer_norm(x, layers.normalized_shape, layers.weight, layers.bias, layers.eps)
    if kind is nn.Flatten:
        return x.flatten(layers.start_dim, layers.end_dim)
    if kind is nn.Identity:
        return x
    return layers(x)


class StateEncoder(nn.Sequential):
    """The team's global state image (C, H, W), flattened, normalized, to ``out_dim`` features (ReLU)."""

    def __init__(self, state_shape: tuple[int, ...], out_dim: int = 64) -> None:
        size = 1
        for d in state_shape:
            size *= int(d)
        super().__init__(nn.Flatten(start_dim=-len(state_shape)), nn.LayerNorm(size), nn.Linear(size, out_dim), nn.ReLU())
        self.out_dim = out_dim
