"""The lawnmower planner (docs/environment.md, "Learners"): the map split into one strip per UAV, each swept
boustrophedon-wise, lanes ``2 * detect_radius + 1`` cells apart so that the sensor discs of neighbouring lanes
meet.

A UAV first flies from the base to its strip, then follows its lanes; it does not avoid obstacles (a
pre-planned pattern, as the paper's "partition search"). Progress along the path is kept per VecEnv slot
and restarts when an observation shows a fresh episode (the belief map still at the prior everywhere).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_mets.envs.geometry import ACTION_DELTAS
from sb3_mets.heuristics.base import HeuristicPolicy

__all__ = ["Lawnmower", "lawnmower_paths"]

_MOVE = {tuple(d): a for a, d in enumerate(ACTION_DELTAS.tolist())}


def lawnmower_paths(grid_size: tuple[int, int], n_uavs: int, detect_radius: float) -> list[list[tuple[int, int]]]:
    """Each UAV's waypoints: the lanes of its strip of the x axis, up and down in turn."""
    nx, ny = grid_size
    reach = max(int(np.floor(detect_radius)), 0)
    spacing = 2 * reach + 1
    paths = []
    for strip in np.array_split(np.arange(nx), n_uavs):
        if strip.size == 0:
            paths.append([])
            continue
        lanes = list(range(int(strip[0]) + reach, int(strip[-1]) + 1, spacing)) or [int(strip[0])]
        if lanes[-1] + reach < strip[-1]:  # the strip's far edge must fall inside the last lane's footprint
            lanes.append(int(strip[-1]))
        path = []
        for k, x in enumerate(lanes):
            ys = range(ny) if k % 2 == 0 else range(ny - 1, -1, -1)
            path += [(x, y) for y in ys]
        paths.append(path)
    return paths


class Lawnmower(HeuristicPolicy):
    """Boustrophedon strip sweeps, made from the VecEnv: ``Lawnmower(venv)``."""

    label = "lawnmower (planner)"

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        cfg = self.config
        self.paths = lawnmower_paths(cfg.grid_size, cfg.n_uavs, cfg.detect_radius)
        self._progress: np.ndarray | None = None

    def _act(self, flat: np.ndarray) -> np.ndarray:
        U = self.n_uavs
        if len(flat) % U:
            raise ValueError(f"{len(flat)} observations are not whole teams of {U} UAVs (one slot per UAV, by copy).")
        if self._progress is None or len(self._progress) != len(flat):
            self._progress = np.zeros(len(flat), dtype=np.int64)
        fresh = np.all(flat[:, self.layout["belief"]] == np.float32(self.config.prior), axis=1)
        self._progress[fresh] = 0
        own = self._cells(flat, "own_cell")[:, 0]
        actions = np.full(len(flat), 8, dtype=np.int64)
        for slot in range(len(flat)):
            path = self.paths[slot % U]
            k = self._progress[slot]
            while k < len(path) and tuple(own[slot]) == path[k]:
                k += 1  # waypoint reached
            self._progress[slot] = k
            if k < len(path):
                step = np.sign(np.asarray(path[k]) - own[slot])
                actions[slot] = _MOVE[(int(step[0]), int(step[1]))]
        return actions
