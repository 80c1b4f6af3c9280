"""The obstacles of every copy: where they stand, where a UAV collides (Eq. 5), and which the UAVs know."""

from __future__ import annotations

import numpy as np

from sb3_mets.envs.geometry import GridGeometry

__all__ = ["ObstacleMaps"]


class ObstacleMaps:
    """Obstacle maps of ``n_copies`` copies, (n_copies, cells + 1) each (the last column is the sink).

    ``true``: an obstacle stands there (the sink too: it reads as one in the LSFV); ``collide``: a UAV there is
    within ``d_safe`` of an obstacle (Eq. 5); ``known``: the UAVs have sensed it (the sink is known);
    ``known_unsafe``: a UAV there would be within ``d_safe`` of a known obstacle (the action masks). A UAV
    senses the obstacles within its LSFV window (docs/environment.md, "One step", phase 3); :meth:`discover`
    finds them with bit masks: each cell holds the mask of the obstacles whose window holds it (one 64-bit word per 64
    obstacles, made when the obstacles are placed), each copy the mask of its obstacles not yet known, and
    a UAV finds ``mask(its cell) & unknown`` — a few operations on (copies, UAVs) words, whatever the batch.
    """

    def __init__(self, geometry: GridGeometry, n_copies: int, n_obstacles: int) -> None:
        self.geometry = g = geometry
        self.n_copies = B = n_copies
        stride = g.n_cells + 1
        self.true = np.zeros((B, stride), dtype=bool)
        self.collide = np.zeros((B, stride), dtype=bool)
        self.known = np.zeros((B, stride), dtype=bool)
        self.known_unsafe = np.zeros((B, stride), dtype=bool)
        self._row_start = g.row_starts(B)
        self._window_ext = np.vstack([g.lsfv_window, np.full((1, g.lsfv_window.shape[1]), g.sink)])  # + the sink's row
        self._allocate(n_obstacles)

    def _allocate(self, n_obstacles: int) -> None:
        B, stride = self.n_copies, self.geometry.n_cells + 1
        self.cells = np.full((B, n_obstacles), self.geometry.sink, dtype=np.int64)  # each copy's, padded with the sink
        words = max(1, (n_obstacles + 63) // 64)
        self._seen_from = np.zeros((B * stride, words), dtype=np.uint64)  # per flat cell: the obstacles in its window
        self._unknown = np.zeros((B, words), dtype=np.uint64)

    def place(self, idx: np.ndarray, cells: np.ndarray) -> None:
        """Put obstacles on ``cells`` (k, n) of copies ``idx`` (k,); none of them known yet."""
        g, sink = self.geometry, self.geometry.sink
        if cells.shape[1] > self.cells.shape[1]:  # a hand-made layout with more obstacles than configured
            old = self.cells
            self._allocate(cells.shape[1])
            self.cells[:, : old.shape[1]] = old
            self._mark_windows(np.setdiff1d(np.arange(self.n_copies), idx))
        self.true[idx] = False
        self.true[idx[:, None], cells] = True
        self.true[idx, sink] = True
        # the neighbourhoods are symmetric: a cell is within d_safe of an obstacle iff the obstacle's d_safe
        # disc holds the cell; off-map neighbours map to the sink, cleared after
        self.collide[idx] = False
        self.collide[idx[:, None, None], g.safety_disc[cells]] = True
        self.collide[idx, sink] = False
        self.cells[idx] = sink
        self.cells[idx[:, None], np.arange(cells.shape[1])[None, :]] = cells
        self._mark_windows(idx)
        self.forget(idx)

    def forget(self, idx: np.ndarray) -> None:
        """No obstacle of copies ``idx`` is known (the sink is)."""
        sink = self.geometry.sink
        self.known[idx] = False
        self.known[idx, sink] = True
        self.known_unsafe[idx] = False
        self._unknown[idx] = _pack_bits(self.cells[idx] != sink, self._unknown.shape[1])

    def _mark_windows(self, idx: np.ndarray) -> None:
        """Obstacle k's bit in every cell of its LSFV window, in copies ``idx`` (the padding's: the sink only)."""
        stride = self.geometry.n_cells + 1
        rows = (idx * stride)[:, None]
        self._seen_from[(np.arange(stride)[None, :] + rows).ravel()] = 0
        for k in range(self.cells.shape[1]):
            word = self._seen_from[:, k // 64]
            word[(self._window_ext[self.cells[idx, k]] + rows).ravel()] |= np.uint64(1 << (k % 64))
        self._seen_from[(rows[:, 0] + self.geometry.sink)] = 0

    def discover(self, uav_cells: np.ndarray, idx: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Mark as known the obstacles within the LSFV window of a UAV at ``uav_cells`` (copies, UAVs), of every
        copy or of copies ``idx``. Returns the newly known ones as (copies, cells) index arrays."""
        if idx is None:
            hits = _or_over_axis1(self._seen_from[uav_cells + self._row_start]) & self._unknown
        else:
            hits = np.zeros_like(self._unknown)
            hits[idx] = _or_over_axis1(self._seen_from[uav_cells + self._row_start[idx]]) & self._unknown[idx]
        if not hits.any():
            return _EMPTY, _EMPTY
        rows = np.flatnonzero(hits.any(axis=1))
        bits = np.unpackbits(hits[rows].astype("<u8").view(np.uint8), axis=1, bitorder="little")
        r, k = np.nonzero(bits[:, : self.cells.shape[1]])
        self._unknown[rows] &= ~hits[rows]
        rows = rows[r]
        cells = self.cells[rows, k]
        self.known[rows, cells] = True
        self.known_unsafe[rows[:, None], self.geometry.safety_disc[cells]] = True
        self.known_unsafe[rows, self.geometry.sink] = False
        return rows, cells


_EMPTY = np.zeros(0, dtype=np.intp)


def _or_over_axis1(m: np.ndarray) -> np.ndarray:
    """The OR over axis 1 (UAVs) of a (copies, UAVs, ...) array, as a few ``|=`` (NumPy's reductions over a
    short axis cost far more)."""
    out = m[:, 0].copy()
    for u in range(1, m.shape[1]):
        out |= m[:, u]
    return out


def _pack_bits(mask: np.ndarray, words: int) -> np.ndarray:
    """(n, K) bool -> (n, words) uint64: bit k of word k // 64 set where ``mask[:, k]``."""
    padded = np.zeros((mask.shape[0], words * 64), dtype=bool)
    padded[:, : mask.shape[1]] = mask
    return np.packbits(padded, axis=1, bitorder="little").view("<u8").astype(np.uint64)
