"""The learners' speed tricks, one helper each, with its reason; docs/PERFORMANCE.md ("Training throughput")
gives what each saves in the training benchmark. Each computes what the plain code does (the same draws,
the same values up to rounding) and differs from it in cost only.

- :func:`sample_categorical`: acting draws from the actor's logits without a ``torch.distributions`` object.
"""

from __future__ import annotations

import torch as th

__all__ = ["sample_categorical"]


def sample_categorical(logits: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """One draw per row of the logits (N, K), and its log-probability: the draw of SB3's
    ``CategoricalDistribution`` (``proba_distribution(logits).get_actions()``) from the same random numbers,
    leaving the generator in the same state, and its ``log_prob`` up to rounding.

    Why: at rollout batch sizes (24 observations per VecEnv step) building and validating the
    ``torch.distributions.Categorical`` object costs more than the 64-64 actor itself. The draw is what
    ``torch.multinomial(probs, 1)`` computes on the CPU for one sample (the probabilities divided by
    exponential draws, then the argmax; ``tests/test_mappo.py`` checks the equality).
    """
    log_probs = th.log_softmax(logits, dim=-1)
    probs = log_probs.exp()
    actions = (probs / th.empty_like(probs).exponential_()).argmax(dim=-1)
    return actions, log_probs.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
