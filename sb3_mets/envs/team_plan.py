"""The team's greedy plan (docs/environment.md, "The team's plan"): the greedy entropy planner's scoring of every
move of every UAV of a team, the UAVs taken in turn.

A move's score is the entropy its sensor footprint would remove (``gain``, bits; with ``plan_sighting_bonus`` each
sighting in it, :mod:`~sb3_mets.envs.sightings`, adds that many bits, and with ``plan_escape_bonus`` each candidate
of the escape cue, :mod:`~sb3_mets.envs.escape_cue`), less a tie-breaking
``DISTANCE_WEIGHT`` bits per cell of distance from the move's cell to the nearest cell still worth scanning (more
than ``UNEXPLORED`` bits), less ``UNSAFE_PENALTY`` where the move ends within ``d_safe`` of a known obstacle. The
UAVs of a team plan in turn, each taking its best move: the cells a UAV will scan count as explored for the UAVs
after it, so the team spreads out instead of flying as one.

One implementation for both readers: the greedy planner (:class:`~sb3_mets.heuristics.GreedyEntropy`, from the
flat observation) and the ego observation's plan part (``ego_plan``, from the core).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sb3_mets.envs.belief import entropy
from sb3_mets.envs.geometry import ACTION_DELTAS

__all__ = [
    "TeamPlan",
    "plan_values",
    "plan_in_turns",
    "next_cells",
    "nearest_distance",
    "DISTANCE_WEIGHT",
    "UNEXPLORED",
    "UNSAFE_PENALTY",
]

UNSAFE_PENALTY = 1e3
DISTANCE_WEIGHT = 1e-2  # bits per cell of distance: only breaks ties between equal gains
UNEXPLORED = 0.5  # bits: a cell with more entropy than this still has something to tell


@dataclass(frozen=True)
class TeamPlan:
    """The plan of ``n`` teams of ``U`` UAVs: ``moves`` (n, U) each UAV's planned move; ``gain`` (n, U, 9) the bits
    each move's footprint would remove after the scans its predecessors planned; ``distance`` (n, U, 9) the
    Chebyshev distance in cells from each move's cell to the nearest cell still worth scanning after them (0 when
    none is left)."""

    moves: np.ndarray
    gain: np.ndarray
    distance: np.ndarray


def plan_values(
    belief: np.ndarray, config, sighted: np.ndarray | None = None, candidates: np.ndarray | None = None
) -> np.ndarray:
    """(n, C + 1) what scanning each cell is worth to the plan, in bits: H(b) of the belief maps ``belief`` (n, C),
    plus ``config.plan_sighting_bonus`` at the ``sighted`` cells and ``config.plan_escape_bonus`` at the escape
    cue's ``candidates`` (each (n, C) bool, or None); the sink (index C) 0."""
    n, C = belief.shape
    h = np.zeros((n, C + 1))
    h[:, :C] = entropy(belief.astype(np.float64))
    if sighted is not None and config.plan_sighting_bonus:
        h[:, :C] += config.plan_sighting_bonus * sighted
    if candidates is not None and config.plan_escape_bonus:
        h[:, :C] += config.plan_escape_bonus * candidates
    return h


def next_cells(own: np.ndarray, grid_size: tuple[int, int]) -> np.ndarray:
    """(..., 9, 2): the cell each move of Fig. 3 leads to from ``own`` (..., 2), clipped at the border (Eq. 4)."""
    nx, ny = grid_size
    return np.clip(own[..., None, :] + ACTION_DELTAS, 0, [nx - 1, ny - 1])


def nearest_distance(todo: np.ndarray, cells: np.ndarray, grid_size: tuple[int, int]) -> np.ndarray:
    """(n, k) float: the Chebyshev distance from each of ``cells`` (n, k, 2) to the nearest cell of ``todo``
    (n, C) bool, 0 where ``todo`` is empty.

    Why not the distances to every cell and their minimum: that is (n, k, C) work for each UAV of each team at
    every step. Here a summed-area table of ``todo`` counts the todo cells in the square of every half side r
    around each cell in four look-ups, and the distance is the smallest r whose square holds one;
    ``python -m sb3_mets.benchmark`` times the ego observation that reads it."""
    nx, ny = grid_size
    n = len(todo)
    w = ny + 1
    table = np.zeros((n, nx + 1, w))
    table[:, 1:, 1:] = todo.reshape(n, nx, ny).cumsum(axis=1).cumsum(axis=2)
    table = table.reshape(n, -1)
    r = np.arange(max(nx, ny))
    x, y = cells[..., 0, None], cells[..., 1, None]  # (n, k, 1)
    x0, x1 = np.maximum(x - r, 0), np.minimum(x + r + 1, nx)
    y0, y1 = np.maximum(y - r, 0), np.minimum(y + r + 1, ny)
    corners = np.stack([x1 * w + y1, x0 * w + y1, x1 * w + y0, x0 * w + y0], axis=-1).reshape(n, -1)
    got = np.take_along_axis(table, corners, axis=1).reshape(*x0.shape, 4)
    holds = (got[..., 0] - got[..., 1] - got[..., 2] + got[..., 3]) > 0.5  # (n, k, r)
    return np.where(holds.any(axis=-1), holds.argmax(axis=-1), 0).astype(np.float64)


def plan_in_turns(
    h: np.ndarray, own: np.ndarray, unsafe: np.ndarray, disc: np.ndarray, cell_xy: np.ndarray, grid_size: tuple[int, int]
) -> TeamPlan:
    """Plan ``n`` teams in turn.

    :param h: (n, C + 1) what scanning each cell is worth in bits (:func:`plan_values`), the sink (index C) 0; not
        changed
    :param own: (n, U, 2) the UAVs' cells, in turn order
    :param unsafe: (n, U, 9) whether each move ends within ``d_safe`` of a known obstacle
    :param disc: (C, D) every cell's sensor footprint (flat cells, the sink off the map)
    :param cell_xy: (C, 2) every cell's (x, y)
    """
    n, U = own.shape[:2]
    C = len(cell_xy)
    ny = grid_size[1]
    h = h.copy()
    moves = np.zeros((n, U), dtype=np.int64)
    gains = np.zeros((n, U, 9))
    distances = np.zeros((n, U, 9))
    nxt = next_cells(own, grid_size)  # (n, U, 9, 2)
    ncell = nxt[..., 0] * ny + nxt[..., 1]
    for u in range(U):
        gain = np.take_along_axis(h, disc[ncell[:, u]].reshape(n, -1), axis=1).reshape(n, 9, -1).sum(-1)
        d = nearest_distance(h[:, :C] > UNEXPLORED, nxt[:, u], grid_size)
        best = (gain - DISTANCE_WEIGHT * d - UNSAFE_PENALTY * unsafe[:, u]).argmax(axis=1)
        moves[:, u], gains[:, u], distances[:, u] = best, gain, d
        np.put_along_axis(h, disc[ncell[np.arange(n), u, best]], 0.0, axis=1)  # the cells it will scan are spoken for
        h[:, C] = 0.0
    return TeamPlan(moves, gains, distances)
