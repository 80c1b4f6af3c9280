"""The ego observation (docs/environment.md, "The ego observation"): what a UAV sees, in a shape that depends on
neither the team size nor the map size.

Around the UAV, a ``canvas × canvas`` grid of blocks at each of a few scales (blocks of ``s × s`` cells, the
UAV in the centre block), six planes per scale, each a block's mean (``PLANES``), then a few scalars
(``SCALARS``). At scales 1, 3 and 9 on an 11-block canvas it sees its own 11 × 11 cells one by one, and 99 × 99
cells (any map up to that side, from anywhere on it) in blocks of 81. There is no agent id and no list of
teammates: the others are a plane.

>>> from sb3_mets.envs import METSConfig
>>> EgoLayout.of(METSConfig(obs_type="ego")).size
2183
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["EgoLayout", "ego_observations", "PLANES", "SCALARS"]

#: per scale, the mean over each block of: b, H(b) (bits), known obstacles, cells scanned this episode, cells on
#: the map, and whether a teammate is in the block (0 or 1; the UAV itself not counted)
PLANES = ("belief", "entropy", "known_obstacles", "scanned", "on_map", "teammates")
#: the time left (1 − t / max_steps), the steps left / 100 (at most 1), the share of the map scanned, the team
#: size / 8 (at most 1) and the map's longer side / 40 (at most 1)
SCALARS = ("time_left", "steps_left", "coverage", "team_size", "map_side")


@dataclass(frozen=True)
class EgoLayout:
    """The parts of the ego observation: ``planes`` (scales × PLANES × canvas × canvas, scale-major), then
    ``scalars`` (SCALARS)."""

    canvas: int
    scales: tuple[int, ...]

    @classmethod
    def of(cls, config) -> EgoLayout:
        return cls(int(config.ego_canvas), tuple(int(s) for s in config.ego_scales))

    @property
    def plane_shape(self) -> tuple[int, int, int]:
        """(planes, canvas, canvas): the scales' planes stacked."""
        return len(self.scales) * len(PLANES), self.canvas, self.canvas

    @property
    def size(self) -> int:
        c, h, w = self.plane_shape
        return c * h * w + len(SCALARS)

    def slices(self) -> dict[str, slice]:
        n = int(np.prod(self.plane_shape))
        return {"planes": slice(0, n), "scalars": slice(n, n + len(SCALARS))}

    @property
    def pad(self) -> int:
        """Cells of padding around the map that the largest scale's outer blocks reach."""
        s = max(self.scales)
        return (self.canvas // 2) * s + s // 2


def _integral(planes: np.ndarray, pad: int) -> np.ndarray:
    """Summed-area tables of the padded planes, (B, X + 2 pad + 1, Y + 2 pad + 1, P): a block's sum is four
    look-ups, whatever its size (the largest scale's 81-cell blocks cost what a cell costs)."""
    B, P, X, Y = planes.shape
    padded = np.zeros((B, X + 2 * pad + 1, Y + 2 * pad + 1, P))
    padded[:, pad + 1 : pad + 1 + X, pad + 1 : pad + 1 + Y] = planes.transpose(0, 2, 3, 1)
    return padded.cumsum(axis=1).cumsum(axis=2)


def ego_observations(core, layout: EgoLayout) -> np.ndarray:
    """The ego observation of every UAV of ``core`` (a :class:`~sb3_mets.envs.core.METSCore`), (n_copies, n_uavs,
    ``layout.size``) float32, in the parts of :class:`EgoLayout`."""
    B, U, C, nx, ny = core.n_copies, core.n_uavs, core.n_cells, core.nx, core.ny
    cfg, tepm = core.config, core.tepm
    uavs = np.zeros((B, C))
    np.add.at(uavs, (np.repeat(np.arange(B), U), core.uav_cell.reshape(-1)), 1.0)
    maps = np.stack(
        [
            tepm.belief[:, :C],
            tepm.entropy[:, :C],
            core.obstacles.known[:, :C],
            tepm.scanned[:, :C],
            np.ones((B, C)),
            uavs,
        ],
        axis=1,
    ).reshape(B, len(PLANES), nx, ny)
    pad, K = layout.pad, layout.canvas
    table = _integral(maps, pad)
    rows = np.arange(B)[:, None, None, None]
    offsets = np.arange(K) - K // 2
    teammates = PLANES.index("teammates")
    out = np.empty((B, U, len(layout.scales), len(PLANES), K, K), dtype=np.float32)
    for k, s in enumerate(layout.scales):
        # the blocks' first cells in the table's coordinates (the table is shifted by pad + 1: its row 0 is zeros)
        x0 = core.uav_xy[..., 0, None] + offsets * s - s // 2 + pad  # (B, U, K)
        y0 = core.uav_xy[..., 1, None] + offsets * s - s // 2 + pad
        X0, Y0 = x0[..., :, None], y0[..., None, :]
        X1, Y1 = X0 + s, Y0 + s
        sums = table[rows, X1, Y1] - table[rows, X0, Y1] - table[rows, X1, Y0] + table[rows, X0, Y0]  # (B, U, K, K, P)
        sums[..., K // 2, K // 2, teammates] -= 1.0  # the UAV itself, always in its centre block
        block = sums.transpose(0, 1, 4, 2, 3)
        block[:, :, teammates] = block[:, :, teammates] > 0.5
        block[:, :, :teammates] /= s * s
        out[:, :, k] = block
    np.clip(out, 0.0, 1.0, out=out)  # the tables' differences are off by rounding (-1e-17 for an empty block)
    steps_left = cfg.max_steps - core.t
    scalars = np.stack(
        [
            1.0 - core.t / cfg.max_steps,
            np.minimum(steps_left / 100.0, 1.0),
            tepm.scanned[:, :C].mean(axis=1),
            np.full(B, min(U / 8.0, 1.0)),
            np.full(B, min(max(nx, ny) / 40.0, 1.0)),
        ],
        axis=1,
    ).astype(np.float32)
    return np.concatenate([out.reshape(B, U, -1), np.broadcast_to(scalars[:, None, :], (B, U, len(SCALARS)))], axis=2)
