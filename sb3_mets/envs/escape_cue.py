"""The escape cue of the ego observation (``ego_escape_cue``; docs/environment.md, "The escape cue"): where a
target the team believed in may have fled to, from the belief map alone.

A cell *vanishes* when a scan takes its b from above ε (a target believed there) to ε or below: the target has
left it, or was never there. A fleeing target moves in a straight line along one of the eight moves, up to
``escape_cells`` cells, and stands still again ``escape_cells`` steps after its alert. So for ``follow`` (by
default ``CUE_STEPS``; 0: to the episode's end, ``escape_cue_follow``) × ``escape_cells`` steps after a vanish,
the cells on its eight rays (1 to ``escape_cells`` cells away) are *candidates* until a scan at or after the
step the target could have stopped there (the vanish step + ``escape_cells`` − 1) looks at them. Per move of
Fig. 3 the UAV sees the share of its footprint's cells that are candidates after the move, and the Chebyshev
distance from the move's cell to the nearest candidate.

The cue holds no target's identity or position: every UAV of a team could keep it from the belief maps it shares.
"""

from __future__ import annotations

import numpy as np

from sb3_mets.envs.team_plan import nearest_distance

__all__ = ["EscapeCue", "CUE_PARTS", "CUE_STEPS"]

#: per move of Fig. 3 (9 each): the share of the move's footprint that is a candidate, and the distance in cells
#: from the move's cell to the nearest candidate (/ 40, at most 1; 1 when there is none)
CUE_PARTS = ("escape_share", "escape_distance")
#: a vanish is followed for this many times ``escape_cells`` steps by default (``escape_cue_follow``'s default)
CUE_STEPS = 3


class EscapeCue:
    """The vanished cells and the last scan of every cell, per copy of a core (``(n_copies, cells + 1)``, the sink
    last), and the cue read from them."""

    def __init__(self, geometry, n_copies: int, confirm_threshold: float, escape_cells: int, follow: int) -> None:
        self.geometry = geometry
        self.eps, self.n_c = float(confirm_threshold), int(escape_cells)
        #: the steps a vanish is followed for (None: to the episode's end)
        self.horizon = int(follow) * self.n_c if follow else None
        shape = (n_copies, geometry.n_cells + 1)
        self.vanished_at = np.full(shape, -1, dtype=np.int64)  # the step of a cell's last vanish (-1: none)
        self.scanned_at = np.full(shape, -1, dtype=np.int64)  # the step of a cell's last scan (-1: none)

    def reset(self, idx: np.ndarray) -> None:
        self.vanished_at[idx] = -1
        self.scanned_at[idx] = -1

    def record_scans(self, t: np.ndarray, cells: np.ndarray, before: np.ndarray, after: np.ndarray) -> None:
        """After the scans of step ``t`` (n_copies,): ``cells`` (n_copies, ...) the cells scanned, flat over the
        copies' rows (``cell + row start``, as the core addresses them), ``before`` and ``after`` their b around
        the scans."""
        step = np.broadcast_to(t.reshape(-1, *[1] * (cells.ndim - 1)), cells.shape)
        self.scanned_at.reshape(-1)[cells] = step
        gone = (before > self.eps) & (after <= self.eps) & (cells % self.scanned_at.shape[1] != self.geometry.sink)
        self.vanished_at.reshape(-1)[cells[gone]] = step[gone]

    def candidates(self, t: np.ndarray) -> np.ndarray:
        """(n_copies, cells + 1) bool: the cells where a target that vanished may stand now (the sink never)."""
        followed = self.vanished_at >= 0
        if self.horizon is not None:
            followed &= t[:, None] - self.vanished_at <= self.horizon
        rows, cells = np.nonzero(followed)
        out = np.zeros(self.vanished_at.shape, dtype=bool)
        if not rows.size:
            return out
        rays = self.geometry.escape_rays[cells]  # (k, 8 · n_c)
        settled = self.vanished_at[rows, cells] + self.n_c - 1  # the first step the target may stand still
        open_ = self.scanned_at[rows[:, None], rays] < settled[:, None]
        out[np.broadcast_to(rows[:, None], rays.shape)[open_], rays[open_]] = True
        out[:, self.geometry.sink] = False
        return out

    def features(self, t: np.ndarray, uav_cell: np.ndarray) -> np.ndarray:
        """The cue of every UAV's nine moves, (n_copies, n_uavs, 18) float32: CUE_PARTS, part-major."""
        g = self.geometry
        B, U = uav_cell.shape
        cand = self.candidates(t)
        nxt = g.move[uav_cell]  # (B, U, 9) each move's cell
        disc = g.scan_disc[nxt]  # (B, U, 9, D)
        share = cand[np.arange(B)[:, None, None, None], disc].mean(axis=3)
        todo = cand[:, : g.n_cells]
        distance = nearest_distance(todo, g.cell_xy[nxt].reshape(B, U * 9, 2), (g.nx, g.ny)).reshape(B, U, 9)
        distance = np.where(todo.any(axis=1)[:, None, None], np.minimum(distance / 40.0, 1.0), 1.0)
        return np.concatenate([share, distance], axis=2).astype(np.float32)
