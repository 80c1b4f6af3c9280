"""The batched target moves equal the one-at-a-time rule of docs/environment.md, "One step", phase 5, also in
crowded scenes."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mets.envs import METSConfig
from sb3_mets.envs.core import ESCAPE_DELTAS, METSCore


def _reference(core: METSCore, movers: np.ndarray):
    """Targets one at a time in index order, per copy, in plain Python."""
    xy = core.targets.xy.copy()
    left = core.targets.escape_left.copy()
    obstacles = core.grid(core.obstacles.true)
    for b in range(core.n_copies):
        for j in range(core.n_targets):
            if not movers[b, j]:
                continue
            x, y = xy[b, j] + core.targets.direction[b, j]
            taken = {tuple(c) for k, c in enumerate(xy[b]) if k != j}
            if not (0 <= x < core.nx and 0 <= y < core.ny) or obstacles[b, x, y] or (x, y) in taken:
                left[b, j] = 0
            else:
                xy[b, j] = (x, y)
    return xy, left


@pytest.mark.parametrize("seed", range(6))
def test_batched_moves_equal_sequential_rule(seed):
    rng = np.random.default_rng(seed)
    cfg = METSConfig(grid_size=(6, 5), n_targets=12, n_obstacles=4, base=(0, 0))
    core = METSCore(cfg, 64)
    core.seed(seed)
    core.reset()
    for _ in range(20):
        movers = rng.random((64, 12)) < 0.7
        core.targets.direction[:] = ESCAPE_DELTAS[rng.integers(0, 8, (64, 12))]
        core.targets.escape_left[:] = 3
        expected_xy, expected_left = _reference(core, movers)
        core.targets._move(movers, np.zeros(core.n_copies, dtype=np.int64), core.obstacles.true.reshape(-1))
        assert np.array_equal(core.targets.xy, expected_xy)
        assert np.array_equal(core.targets.escape_left, expected_left)
        cells = core.targets.xy[..., 0] * core.ny + core.targets.xy[..., 1]
        assert np.array_equal(core.targets.cell, cells)
        for b in range(64):  # the occupancy map follows
            assert (np.flatnonzero(core.targets.at[b] >= 0) == np.sort(cells[b])).all()
            assert (core.targets.at[b, cells[b]] == np.arange(12)).all()
