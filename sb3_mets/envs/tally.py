"""The episode metrics' counters of every copy (docs/environment.md, "Reward and metrics")."""

from __future__ import annotations

import numpy as np

__all__ = ["EpisodeTally"]


class EpisodeTally:
    """The one owner of what an episode counts, per copy: the reward, the UAVs in collision, first searches,
    searches again, false alarms, escapes (those in which the target moved) and first searches of targets that
    had not yet started an escape. The core adds each step's events to it (the targets report their escapes and
    searches; they keep no count)."""

    def __init__(self, n_copies: int) -> None:
        self.reward = np.zeros(n_copies)
        self.collisions = np.zeros(n_copies, dtype=np.int64)
        self.first = np.zeros(n_copies, dtype=np.int64)
        self.again = np.zeros(n_copies, dtype=np.int64)
        self.false_alarms = np.zeros(n_copies, dtype=np.int64)
        self.escapes = np.zeros(n_copies, dtype=np.int64)
        self.first_before_escape = np.zeros(n_copies, dtype=np.int64)

    def reset(self, idx) -> None:
        """Nothing counted yet in copies ``idx``."""
        for counts in vars(self).values():
            counts[idx] = 0
