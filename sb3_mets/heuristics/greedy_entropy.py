"""The greedy entropy planner (docs/environment.md, "Learners"): each UAV takes the move whose sensor footprint holds the most
uncertainty, keeping ``d_safe`` from known obstacles and heading for unexplored cells when nothing near
is left to learn.

UAVs of one env copy plan in agent order: the cells a UAV will scan are counted as explored for the UAVs
after it, so the team spreads out instead of flying as one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_mets.envs.belief import entropy
from sb3_mets.envs.geometry import ACTION_DELTAS, GridGeometry
from sb3_mets.heuristics.base import HeuristicPolicy

__all__ = ["GreedyEntropy"]

_UNSAFE_PENALTY = 1e3
_DISTANCE_WEIGHT = 1e-2  # bits per cell of distance: only breaks ties between equal gains
_UNEXPLORED = 0.5  # bits: a cell with more entropy than this still has something to tell


class GreedyEntropy(HeuristicPolicy):
    """Greedy entropy reduction with obstacle keep-out, made from the VecEnv: ``GreedyEntropy(venv)``."""

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        cfg = self.config
        geometry = GridGeometry(cfg)
        self._disc = geometry.scan_disc  # footprint of each cell
        self._xy = geometry.cell_xy
        self._half = cfg.obstacle_radius
        self._win = 2 * cfg.obstacle_radius + 1

    def _act(self, flat: np.ndarray) -> np.ndarray:
        cfg, U = self.config, self.n_uavs
        if len(flat) % U:
            raise ValueError(f"{len(flat)} observations are not whole teams of {U} UAVs (one slot per UAV, by copy).")
        nx, ny = cfg.grid_size
        C = nx * ny
        teams = flat.reshape(-1, U, flat.shape[1])
        n = len(teams)
        own = self._cells(flat, "own_cell").reshape(n, U, 2)
        h = np.append(entropy(teams[:, 0, self.layout["belief"]]), np.zeros((n, 1)), axis=1)  # (n, C + 1), sink 0
        lsfv = teams[:, :, self.layout["lsfv"]].reshape(n, U, self._win, self._win)
        actions = np.zeros((n, U), dtype=np.int64)
        for u in range(U):
            nxt = np.clip(own[:, u, None, :] + ACTION_DELTAS[None], 0, [nx - 1, ny - 1])  # (n, 9, 2)
            ncell = nxt[..., 0] * ny + nxt[..., 1]
            gain = np.take_along_axis(h, self._disc[ncell].reshape(n, -1), axis=1).reshape(n, 9, -1).sum(-1)
            unsafe = self._unsafe(lsfv[:, u], own[:, u], nxt)
            # distance from each candidate cell to the nearest cell still worth scanning
            todo = h[:, :C] > _UNEXPLORED
            d = np.abs(nxt[:, :, None, :] - self._xy[None, None]).max(-1).astype(np.float64)  # Chebyshev
            d = np.where(todo[:, None, :], d, np.inf).min(-1)
            d = np.where(np.isfinite(d), d, 0.0)
            score = gain - _DISTANCE_WEIGHT * d - _UNSAFE_PENALTY * unsafe
            best = score.argmax(axis=1)
            actions[:, u] = best
            # the cells this UAV will scan are spoken for
            claimed = self._disc[ncell[np.arange(n), best]]
            np.put_along_axis(h, claimed, 0.0, axis=1)
            h[:, C] = 0.0
        return actions.reshape(-1)

    def _unsafe(self, lsfv: np.ndarray, own: np.ndarray, nxt: np.ndarray) -> np.ndarray:
        """(n, 9) whether each candidate cell lies within d_safe of a known obstacle seen in the LSFV."""
        cfg = self.config
        nx, ny = cfg.grid_size
        half = self._half
        n = len(own)
        # known obstacle cells = -1 entries of the LSFV that lie on the map
        ox = own[:, 0, None, None] + np.arange(-half, half + 1)[None, :, None]
        oy = own[:, 1, None, None] + np.arange(-half, half + 1)[None, None, :]
        on_map = (ox >= 0) & (ox < nx) & (oy >= 0) & (oy < ny)
        obstacle = (lsfv <= -0.5) & on_map  # (n, win, win)
        dx = nxt[:, :, 0, None, None] - ox[:, None]  # (n, 9, win, win)
        dy = nxt[:, :, 1, None, None] - oy[:, None]
        near = (dx * dx + dy * dy) <= cfg.d_safe**2 + 1e-9
        return (near & obstacle[:, None]).reshape(n, 9, -1).any(-1)
