"""Value normalization as in the official MAPPO code (Yu et al. 2022): running mean and mean-square of
the returns with exponential decay and debiasing; the critic learns normalized values.

Written by hand: SB3's ``RunningMeanStd`` normalizes observations (no decay, no debiasing, not a module
that saves with the policy).
"""

from __future__ import annotations

import torch as th
from torch import nn

__all__ = ["ValueNorm"]


class ValueNorm(nn.Module):
    """Running statistics of returns, saved with the policy (buffers).

    :param beta: decay of the running moments (official MAPPO: 0.99999)
    :param epsilon: floor of the debiasing term and the variance
    """

    def __init__(self, beta: float = 0.99999, epsilon: float = 1e-5) -> None:
        super().__init__()
        self.beta, self.epsilon = beta, epsilon
        self.register_buffer("running_mean", th.zeros(()))
        self.register_buffer("running_mean_sq", th.zeros(()))
        self.register_buffer("debiasing_term", th.zeros(()))

    def mean_var(self) -> tuple[th.Tensor, th.Tensor]:
        debias = self.debiasing_term.clamp(min=self.epsilon)
        mean = self.running_mean / debias
        mean_sq = self.running_mean_sq / debias
        return mean, (mean_sq - mean**2).clamp(min=1e-2)

    @th.no_grad()
    def update(self, x: th.Tensor) -> None:
        x = x.detach().float()
        self.running_mean.mul_(self.beta).add_(x.mean() * (1.0 - self.beta))
        self.running_mean_sq.mul_(self.beta).add_((x**2).mean() * (1.0 - self.beta))
        self.debiasing_term.mul_(self.beta).add_(1.0 - self.beta)

    def normalize(self, x: th.Tensor) -> th.Tensor:
        mean, var = self.mean_var()
        return (x - mean) / var.sqrt()

    def denormalize(self, x: th.Tensor) -> th.Tensor:
        return self.frozen_denormalizer()(x)

    def frozen_denormalizer(self):
        """``denormalize`` with the present statistics computed once (the same values to the bit): for a
        rollout, over which they do not change; two operations per call instead of nine."""
        mean, var = self.mean_var()
        std = var.sqrt()
        return lambda x: x * std + mean
