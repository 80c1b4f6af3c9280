"""The grid's geometry: cells, moves and neighbourhoods (docs/environment.md, "The scenario" and "One step"), as
look-up tables.

Cells are addressed by a flat index ``x * N_y + y``. Every per-cell array of the core has one extra "sink"
column at index ``N_x * N_y``: the neighbourhood tables map off-map cells there, so that disc and window
look-ups need no masks (the sink is never counted, and reads as an obstacle in the LSFV).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ACTION_NAMES", "ACTION_DELTAS", "ESCAPE_DELTAS", "GridGeometry", "zone_matrix"]

#: Fig. 3's nine moves in index order; "up" is +y.
ACTION_NAMES = ("left-up", "up", "right-up", "left-down", "down", "right-down", "left", "right", "stay")
ACTION_DELTAS = np.array([(-1, 1), (0, 1), (1, 1), (-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (0, 0)], dtype=np.int64)
#: the eight escape directions of a target (the eight moves)
ESCAPE_DELTAS = ACTION_DELTAS[:8]


def disc_offsets(radius: float) -> np.ndarray:
    """(dx, dy) of the cells within Euclidean distance ``radius`` (a disc; 13 cells at radius 2)."""
    r = int(np.floor(radius))
    return np.array([(dx, dy) for dx in range(-r, r + 1) for dy in range(-r, r + 1) if dx * dx + dy * dy <= radius**2 + 1e-9])


def square_offsets(half: int) -> np.ndarray:
    """(dx, dy) of the cells within Chebyshev distance ``half`` (a (2 half + 1)² square), dx-major."""
    return np.array([(dx, dy) for dx in range(-half, half + 1) for dy in range(-half, half + 1)])


def ray_offsets(length: int) -> np.ndarray:
    """(dx, dy) of the cells 1 to ``length`` steps along each of the eight escape directions, direction-major."""
    return np.array([k * d for d in ESCAPE_DELTAS for k in range(1, length + 1)], dtype=np.int64).reshape(-1, 2)


def zone_matrix(nx: int, ny: int) -> np.ndarray:
    """The GCLA global TEPM convolution (§3.2.2, Fig. 6) as a (cells, 9) averaging matrix.

    The map is split into a 3 × 3 partition (``np.array_split`` sizes along each axis); column k is the
    mean over the zone in the direction of action k (the centre zone for "stay").
    """
    xbin = np.concatenate([np.full(len(a), i) for i, a in enumerate(np.array_split(np.arange(nx), 3))])
    ybin = np.concatenate([np.full(len(a), i) for i, a in enumerate(np.array_split(np.arange(ny), 3))])
    m = np.zeros((nx * ny, 9))
    for k, (dx, dy) in enumerate(ACTION_DELTAS):
        inzone = (xbin[:, None] == dx + 1) & (ybin[None, :] == dy + 1)
        m[inzone.ravel(), k] = 1.0 / inzone.sum()
    return m


class GridGeometry:
    """The look-up tables of one scenario's grid (shared by every copy of a core).

    ``scan_disc``, ``lsfv_window``, ``safety_disc``, ``alert_disc``, ``ascent_area``: for every cell, the flat
    indices of its neighbourhood (the sink where off the map): the sensor footprint (Eq. 2, radius n_u), the
    LSFV window (Chebyshev n_o), the collision disc (Eq. 5, d_safe), the targets' alert disc (n_t) and the
    GCLA ascent area (Chebyshev n_c). ``move``: the next cell of every (cell, action), clipped at the border
    (Eq. 4).
    """

    def __init__(self, config) -> None:
        self.nx, self.ny = nx, ny = config.grid_size
        self.n_cells = C = nx * ny
        self.sink = C
        xs, ys = np.divmod(np.arange(C), ny)
        self.cell_xy = np.stack([xs, ys], axis=1).astype(np.int64)
        self.scan_offsets = disc_offsets(config.detect_radius)
        self.scan_disc = self._table(self.scan_offsets)
        self.lsfv_window = self._table(square_offsets(config.obstacle_radius))
        self.safety_disc = self._table(disc_offsets(config.d_safe))
        self.alert_disc = self._table(disc_offsets(config.target_alert_radius))
        self.ascent_area = self._table(square_offsets(config.escape_cells))
        #: every cell's eight escape rays, 1 to n_c cells along each move (the escape cue's candidates)
        self.escape_rays = self._table(ray_offsets(config.escape_cells))
        mx = np.clip(xs[:, None] + ACTION_DELTAS[None, :, 0], 0, nx - 1)
        my = np.clip(ys[:, None] + ACTION_DELTAS[None, :, 1], 0, ny - 1)
        self.move = (mx * ny + my).astype(np.int64)
        bx, by = config.base
        self.base_cell = bx * ny + by
        #: where targets and obstacles may be placed: outside the base's 3 × 3 neighbourhood
        self.placeable = np.flatnonzero((np.abs(xs - bx) > 1) | (np.abs(ys - by) > 1))
        self.zones = zone_matrix(nx, ny)

    def row_starts(self, n_copies: int) -> np.ndarray:
        """(n_copies, 1): where each copy's row starts in a flattened (n_copies, cells + 1) array, so that
        ``cell + row_starts`` addresses copy i's cell in one 1-D index (cheaper than 2-D fancy indexing)."""
        return (np.arange(n_copies) * (self.n_cells + 1))[:, None]

    def _table(self, offsets: np.ndarray) -> np.ndarray:
        """For every cell, the flat indices of ``cell + offset`` (the sink where off the map)."""
        px = self.cell_xy[:, :1] + offsets[None, :, 0]
        py = self.cell_xy[:, 1:] + offsets[None, :, 1]
        inside = (px >= 0) & (px < self.nx) & (py >= 0) & (py < self.ny)
        return np.where(inside, px * self.ny + py, self.sink).astype(np.intp)

    def cells(self, xy, name: str, count: int | None = None) -> np.ndarray:
        """Flat indices of (x, y) cells, or a ValueError naming ``name`` and what is wrong."""
        xy = np.asarray(xy, dtype=np.int64).reshape(-1, 2)
        if count is not None and len(xy) != count:
            raise ValueError(f"place: {name} needs {count} cells, got {len(xy)}.")
        if len(xy) and ((xy < 0).any() or (xy[:, 0] >= self.nx).any() or (xy[:, 1] >= self.ny).any()):
            raise ValueError(f"place: {name} {xy.tolist()} has a cell off the {self.nx}x{self.ny} grid.")
        return xy[:, 0] * self.ny + xy[:, 1]
