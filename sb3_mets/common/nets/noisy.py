"""NoisyNet's factorised Gaussian linear layer (Fortunato et al. 2018), the "noise network" of the STEE
critic (§3.2.1, Fig. 5): weights w = μ_w + σ_w ⊙ ε_w and biases b = μ_b + σ_b ⊙ ε_b with learnable μ and σ.

Noise is drawn by :meth:`NoisyLinear.reset_noise` and used while the module is in training mode; in eval
mode (``module.eval()``, as SB3's deterministic prediction sets it) the layer uses the mean weights.
"""

from __future__ import annotations

import math

import torch as th
from torch import nn

__all__ = ["NoisyLinear", "reset_noise"]


def _scaled(x: th.Tensor) -> th.Tensor:
    return x.sign() * x.abs().sqrt()


class NoisyLinear(nn.Module):
    """Factorised Gaussian noisy linear layer.

    :param in_features: input size
    :param out_features: output size
    :param sigma0: initial σ scale; σ starts at ``sigma0 / sqrt(in_features)`` (the paper's σ0 = 0.5)
    """

    def __init__(self, in_features: int, out_features: int, sigma0: float = 0.5) -> None:
        super().__init__()
        self.in_features, self.out_features, self.sigma0 = in_features, out_features, sigma0
        self.weight_mu = nn.Parameter(th.empty(out_features, in_features))
        self.weight_sigma = nn.Parameter(th.empty(out_features, in_features))
        self.bias_mu = nn.Parameter(th.empty(out_features))
        self.bias_sigma = nn.Parameter(th.empty(out_features))
        self.register_buffer("eps_in", th.zeros(in_features))
        self.register_buffer("eps_out", th.zeros(out_features))
        self.reset_parameters()
        self.reset_noise()

    def reset_parameters(self) -> None:
        bound = 1.0 / math.sqrt(self.in_features)
        nn.init.uniform_(self.weight_mu, -bound, bound)
        nn.init.uniform_(self.bias_mu, -bound, bound)
        nn.init.constant_(self.weight_sigma, self.sigma0 / math.sqrt(self.in_features))
        nn.init.constant_(self.bias_sigma, self.sigma0 / math.sqrt(self.in_features))

    @th.no_grad()
    def reset_noise(self, generator: th.Generator | None = None) -> None:
        """Draw new factorised noise ε_w = f(ε_out) f(ε_in)ᵀ, ε_b = f(ε_out), f(x) = sign(x) sqrt|x|."""
        self.eps_in.copy_(_scaled(th.randn(self.in_features, generator=generator, device=self.eps_in.device)))
        self.eps_out.copy_(_scaled(th.randn(self.out_features, generator=generator, device=self.eps_out.device)))

    def weight_bias(self) -> tuple[th.Tensor, th.Tensor]:
        """The weights and biases this layer applies: μ + σ ⊙ ε in training mode, the means μ in eval mode."""
        if not self.training:
            return self.weight_mu, self.bias_mu
        weight = self.weight_mu + self.weight_sigma * th.outer(self.eps_out, self.eps_in)
        bias = self.bias_mu + self.bias_sigma * self.eps_out
        return weight, bias

    def forward(self, x: th.Tensor) -> th.Tensor:
        return nn.functional.linear(x, *self.weight_bias())

    def extra_repr(self) -> str:
        return f"in_features={self.in_features}, out_features={self.out_features}, sigma0={self.sigma0}"


def reset_noise(module: nn.Module) -> None:
    """Resample the noise of every :class:`NoisyLinear` inside ``module``."""
    for m in module.modules():
        if isinstance(m, NoisyLinear):
            m.reset_noise()
