"""The team plan's sightings (``plan_sighting_bonus``; docs/environment.md, "The team's plan"): the cells whose
belief rose at its last change and is still at most ε.

With truthful scans only a target makes a scan report "target", and only that report raises b (without GCLA).
A target that fled into a cell already seen empty (b = 0.1 or 0.01) raises it at the next look to 0.5 or 0.08,
which holds about as much entropy as a cell seen empty once: the entropy alone does not tell the planner that a
target stands there, two more looks from a search again. The sightings do, from the belief maps alone: every UAV
of a team, and the greedy planner from its observations, keeps the same ones.

One implementation for both readers, :class:`FollowedMaps`: the core (which the ego observation and the imitation
read) and the greedy planner (:class:`~sb3_mets.heuristics.GreedyEntropy`, from the flat observation's belief map)
follow the sightings and the escape cue (:mod:`~sb3_mets.envs.escape_cue`) from one belief map to the next.
"""

from __future__ import annotations

import numpy as np

from sb3_mets.envs.escape_cue import EscapeCue

__all__ = ["Sightings", "FollowedMaps"]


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


class FollowedMaps:
    """What a team follows from one belief map to the next, per env copy: the sightings and, with
    ``ego_escape_cue`` or ``plan_escape_bonus``, the escape cue, whose scans are the discs of the UAVs' cells
    after each step (read before and after from the two belief maps: the last observation's and this one's).

    :param n: env copies
    :param belief: (n, C) the copies' belief maps at their episodes' start
    """

    @staticmethod
    def needed(config) -> bool:
        """Whether a core of ``config`` follows anything: the escape cue in its observation, or a plan bonus."""
        return bool(config.ego_escape_cue or config.plan_escape_bonus or config.plan_sighting_bonus)

    def __init__(self, config, geometry, n: int, belief: np.ndarray) -> None:
        self.config, self.n = config, n
        self._C = C = geometry.n_cells
        self._disc = geometry.scan_disc
        self._rows = np.arange(n)[:, None, None]  # each copy's row, for the flat look-ups
        self.sightings = Sightings(n, C, config.confirm_threshold)
        cued = config.ego_escape_cue or config.plan_escape_bonus
        self.cue = (
            EscapeCue(geometry, n, config.confirm_threshold, config.escape_cells, config.escape_cue_follow) if cued else None
        )
        self.t = np.zeros(n, dtype=np.int64)
        self.start(np.arange(n), belief)

    def start(self, idx: np.ndarray, belief: np.ndarray) -> None:
        """Copies ``idx`` start an episode with the belief maps ``belief``."""
        self.sightings.reset(idx, belief)
        self.t[idx] = 0
        if self.cue is not None:
            self.cue.reset(idx)

    def step(self, moved: np.ndarray, belief: np.ndarray, uav_cells: np.ndarray) -> None:
        """The copies ``moved`` (n,) bool took a step to the belief maps ``belief`` (n, C), their UAVs now on the
        flat cells ``uav_cells`` (n, U)."""
        self.t[moved] += 1
        if self.cue is not None and moved.any():
            C = self._C
            disc = self._disc[uav_cells][moved]  # (k, U, D) the step's scans, the sink (C) off the map
            rows = self._rows[moved]
            cells = disc + rows * (C + 1)  # flat over the cue's rows, which keep a sink
            on_map = np.minimum(disc, C - 1) + rows * C  # the sink reads a cell's b, which the cue ignores there
            before = self.sightings.last.reshape(-1)[on_map]
            self.cue.record_scans(self.t[moved], cells, before, belief.reshape(-1)[on_map])
        self.sightings.update(np.where(moved[:, None], belief, self.sightings.last))

    def now(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """What the plan adds now: the sightings and the escape cue's candidates ((n, C) bool), each None without
        its bonus."""
        cfg = self.config
        sighted = self.sightings.cells() if cfg.plan_sighting_bonus else None
        candidates = self.cue.candidates(self.t)[:, : self._C] if cfg.plan_escape_bonus else None
        return sighted, candidates
