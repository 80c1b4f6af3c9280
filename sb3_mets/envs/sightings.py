"""The team plan's sightings (``plan_sighting_bonus``; docs/environment.md, "The team's plan"): the cells whose
belief rose at its last change and is still at most ε.

With truthful scans only a target makes a scan report "target", and only that report raises b (without GCLA).
A target that fled into a cell already seen empty (b = 0.1 or 0.01) raises it at the next look to 0.5 or 0.08,
which holds about as much entropy as a cell seen empty once: the entropy alone does not tell the planner that a
target stands there, two more looks from a search again. The sightings do, from the belief maps alone: every UAV
of a team, and the greedy planner from its observations, keeps the same ones.

One implementation for both readers: the core (which the ego observation's plan and the imitation read) and the
greedy planner (:class:`~sb3_mets.heuristics.GreedyEntropy`, from the flat observation's belief map).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Sightings"]


class Sightings:
    """The sightings of ``n`` copies' belief maps of ``cells`` cells, followed from one belief map to the next.

    :param confirm_threshold: ε of Eq. 11: a cell above it holds a target already searched, no sighting
    """

    def __init__(self, n: int, cells: int, confirm_threshold: float) -> None:
        self.eps = float(confirm_threshold)
        self.last = np.zeros((n, cells), dtype=np.float32)  # each copy's belief map when last seen
        self.rose = np.zeros((n, cells), dtype=bool)  # whether each cell's b rose at its last change

    def reset(self, idx: np.ndarray, belief: np.ndarray) -> None:
        """Copies ``idx`` start an episode with the belief maps ``belief`` (n, cells): no sighting yet."""
        self.last[idx] = belief[idx]
        self.rose[idx] = False

    def update(self, belief: np.ndarray) -> None:
        """Follow every copy to its belief map ``belief`` (n, cells) now."""
        changed = belief != self.last
        self.rose[changed] = belief[changed] > self.last[changed]
        self.last[...] = belief

    def cells(self) -> np.ndarray:
        """(n, cells) bool: the sightings now, the cells whose b rose at its last change and is at most ε."""
        return self.rose & (self.last <= self.eps)
