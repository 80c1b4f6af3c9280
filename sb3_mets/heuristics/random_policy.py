"""The random planner: every UAV picks one of the 9 moves uniformly, from a seeded generator."""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_mets.heuristics.base import HeuristicPolicy

__all__ = ["RandomPolicy"]


class RandomPolicy(HeuristicPolicy):
    """Uniform random moves.

    :param env: the METS env the planner acts in
    :param seed: seed of its generator (None: fresh entropy)
    """

    label = "random (planner)"

    def __init__(self, env: Any, seed: int | None = None) -> None:
        super().__init__(env)
        self.rng = np.random.default_rng(seed)

    def _act(self, flat: np.ndarray) -> np.ndarray:
        return self.rng.integers(0, 9, size=len(flat))
