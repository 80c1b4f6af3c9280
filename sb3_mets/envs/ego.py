"""The ego observation (docs/environment.md, "The ego observation"): what a UAV sees, in a shape that depends on
neither the team size nor the map size.

Around the UAV, a ``canvas × canvas`` grid of blocks at each of a few scales (blocks of ``s × s`` cells, the
UAV in the centre block), six planes per scale, each a block's mean (``PLANES``), then a few scalars
(``SCALARS``). At scales 1, 3 and 9 on an 11-block canvas it sees its own 11 × 11 cells one by one, and 99 × 99
cells (any map up to that side, from anywhere on it) in blocks of 81. There is no one-hot agent id and no list
of teammates: the others are a plane, and the UAV's rank in its team one scalar.

>>> from sb3_mets.envs import METSConfig
>>> EgoLayout.of(METSConfig(obs_type="ego")).size
2184
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["EgoLayout", "ego_observations", "PLANES", "SCALARS"]

#: per scale, the mean over each block of: b, H(b) (bits), known obstacles, cells scanned this episode, cells on
#: the map, and whether a teammate is in the block (0 or 1; the UAV itself not counted)
PLANES = ("belief", "entropy", "known_obstacles", "scanned", "on_map", "teammates")
#: the time left (1 − t / max_steps), the steps left / 100 (at most 1), the share of the map scanned, the team
#: size / 8 (at most 1), the map's longer side / 40 (at most 1), and the UAV's rank in its team, i / (N_u − 1)
#: (0 for a lone UAV): UAVs on one cell see the same planes, and a deterministic policy would move them as one
SCALARS = ("time_left", "steps_left", "coverage", "team_size", "map_side", "rank")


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

    def as_dict(self) -> dict[str, list[int]]:
        """Each part's [start, stop) (what export writes into ``actor.json``)."""
        return {name: [part.start, part.stop] for name, part in self.slices().items()}


def _integral(planes: np.ndarray) -> np.ndarray:
    """Summed-area tables of the planes, (B, X + 1, Y + 1, P): ``table[b, i, j]`` sums the cells [0, i) × [0, j),
    so that a block's sum is four look-ups whatever its size (the largest scale's 81-cell blocks cost what a cell
    costs), and a block's corners clipped to [0, X] × [0, Y] sum its cells on the map."""
    B, P, X, Y = planes.shape
    table = np.zeros((B, X + 1, Y + 1, P))
    np.cumsum(planes.transpose(0, 2, 3, 1), axis=1, out=table[:, 1:, 1:])
    np.cumsum(table[:, 1:, 1:], axis=2, out=table[:, 1:, 1:])
    return table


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
    K, S, P = layout.canvas, len(layout.scales), len(PLANES)
    table = _integral(maps).reshape(B, -1, P)  # (B, (X + 1)(Y + 1), P)
    scales = np.array(layout.scales)
    first = (np.arange(K) - K // 2) * scales[:, None] - scales[:, None] // 2  # (S, K) each block's first cell offset
    # the blocks' first cells, and one past their last, clipped to the map: (B, U, S, K)
    x0 = core.uav_xy[..., 0, None, None] + first
    y0 = core.uav_xy[..., 1, None, None] + first
    X0, X1 = np.clip(x0, 0, nx)[..., :, None], np.clip(x0 + scales[:, None], 0, nx)[..., :, None]
    Y0, Y1 = np.clip(y0, 0, ny)[..., None, :], np.clip(y0 + scales[:, None], 0, ny)[..., None, :]
    # the four corners of every block, as flat table indices, gathered at once: (4, B, U, S, K, K)
    corners = np.stack([X1 * (ny + 1) + Y1, X0 * (ny + 1) + Y1, X1 * (ny + 1) + Y0, X0 * (ny + 1) + Y0])
    got = table[np.arange(B)[:, None], corners.reshape(4, B, -1)]  # (4, B, U·S·K·K, P)
    sums = (got[0] - got[1] - got[2] + got[3]).reshape(B, U, S, K, K, P).transpose(0, 1, 2, 5, 3, 4)
    teammates = PLANES.index("teammates")
    sums[:, :, :, teammates, K // 2, K // 2] -= 1.0  # the UAV itself, always in its centre block
    out = np.empty((B, U, S, P, K, K), dtype=np.float32)
    out[:, :, :, :teammates] = sums[:, :, :, :teammates] / (scales * scales)[:, None, None, None]
    out[:, :, :, teammates] = sums[:, :, :, teammates] > 0.5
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
    rank = np.broadcast_to((np.arange(U) / max(U - 1, 1)).astype(np.float32)[None, :, None], (B, U, 1))
    team = np.broadcast_to(scalars[:, None, :], (B, U, len(SCALARS) - 1))
    return np.concatenate([out.reshape(B, U, -1), team, rank], axis=2)
