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

from sb3_mets.envs.escape_cue import CUE_PARTS

__all__ = ["EgoLayout", "ego_observations", "map_table", "team_map", "PLANES", "SCALARS", "TEAM_PLANES", "PLAN_PARTS"]

#: per scale, the mean over each block of: b, H(b) (bits), known obstacles, cells scanned this episode, cells on
#: the map, and whether a teammate is in the block (0 or 1; the UAV itself not counted)
PLANES = ("belief", "entropy", "known_obstacles", "scanned", "on_map", "teammates")
#: the time left (1 − t / max_steps), the steps left / 100 (at most 1), the share of the map scanned, the team
#: size / 8 (at most 1), the map's longer side / 40 (at most 1), and the UAV's rank in its team, i / (N_u − 1)
#: (0 for a lone UAV): UAVs on one cell see the same planes, and a deterministic policy would move them as one
SCALARS = ("time_left", "steps_left", "coverage", "team_size", "map_side", "rank")


#: with ``ego_plan``, per move of Fig. 3 (9 each): the team plan's gain (bits over the footprint's cells, in
#: [0, 1]), its distance to the nearest cell worth scanning (cells / 40, at most 1), and the planned move (one-hot)
#: (docs/environment.md, "The team's plan")
PLAN_PARTS = ("plan_gain", "plan_distance", "plan_move")

#: the team map's planes: as PLANES, with the share of the team in each block in place of the teammates
TEAM_PLANES = ("belief", "entropy", "known_obstacles", "scanned", "on_map", "uavs")


@dataclass(frozen=True)
class EgoLayout:
    """The parts of the ego observation: ``planes`` (scales × PLANES × canvas × canvas, scale-major), then
    ``scalars`` (SCALARS), then with ``plan`` the team plan's ``plan`` (PLAN_PARTS × 9 moves, part-major), then
    with ``escape`` the escape cue's ``escape`` (CUE_PARTS × 9 moves, part-major)."""

    canvas: int
    scales: tuple[int, ...]
    plan: bool = False
    #: ``"ego_dict"``'s state: the team map, then (``ego_agent_state``) the UAV's own ego observation
    agent_state: bool = False
    escape: bool = False

    @classmethod
    def of(cls, config) -> EgoLayout:
        scales = tuple(int(s) for s in config.ego_scales)
        flags = bool(config.ego_plan), bool(config.ego_agent_state), bool(config.ego_escape_cue)
        return cls(int(config.ego_canvas), scales, *flags)

    @property
    def plane_shape(self) -> tuple[int, int, int]:
        """(planes, canvas, canvas): the scales' planes stacked."""
        return len(self.scales) * len(PLANES), self.canvas, self.canvas

    @property
    def size(self) -> int:
        c, h, w = self.plane_shape
        return c * h * w + len(SCALARS) + self.plan * 9 * len(PLAN_PARTS) + self.escape * 9 * len(CUE_PARTS)

    @property
    def team_size(self) -> int:
        """Length of the team map (:func:`team_map`): its planes, then the scalars but the rank."""
        return len(TEAM_PLANES) * self.canvas * self.canvas + len(SCALARS) - 1

    @property
    def state_size(self) -> int:
        """Length of ``"ego_dict"``'s state: the team map, and with ``agent_state`` the UAV's ego observation."""
        return self.team_size + self.agent_state * self.size

    def slices(self) -> dict[str, slice]:
        n = int(np.prod(self.plane_shape))
        parts = {"planes": slice(0, n), "scalars": slice(n, n + len(SCALARS))}
        end = n + len(SCALARS)
        if self.plan:
            parts["plan"] = slice(end, end + 9 * len(PLAN_PARTS))
            end += 9 * len(PLAN_PARTS)
        if self.escape:
            parts["escape"] = slice(end, self.size)
        return parts

    def plan_move_window(self) -> tuple[int, int]:
        """[start, stop) of the plan's move one-hot (the plan part's last 9 values; needs ``plan``)."""
        stop = self.slices()["plan"].stop
        return stop - 9, stop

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


def _map_planes(core) -> np.ndarray:
    """(n_copies, planes, N_x, N_y): b, H(b), known obstacles, scanned, on the map, UAVs per cell."""
    B, U, C = core.n_copies, core.n_uavs, core.n_cells
    tepm = core.tepm
    uavs = np.zeros((B, C))
    np.add.at(uavs, (np.repeat(np.arange(B), U), core.uav_cell.reshape(-1)), 1.0)
    planes = [tepm.belief[:, :C], tepm.entropy[:, :C], core.obstacles.known[:, :C], tepm.scanned[:, :C], np.ones((B, C)), uavs]
    return np.stack(planes, axis=1).reshape(B, len(PLANES), core.nx, core.ny)


def _scalars(core) -> np.ndarray:
    """(n_copies, 5): the scalars every UAV of a team shares (SCALARS but the rank)."""
    B, U, nx, ny, cfg = core.n_copies, core.n_uavs, core.nx, core.ny, core.config
    return np.stack(
        [
            1.0 - core.t / cfg.max_steps,
            np.minimum((cfg.max_steps - core.t) / 100.0, 1.0),
            core.tepm.scanned[:, : core.n_cells].mean(axis=1),
            np.full(B, min(U / 8.0, 1.0)),
            np.full(B, min(max(nx, ny) / 40.0, 1.0)),
        ],
        axis=1,
    ).astype(np.float32)


def _block_sums(table: np.ndarray, rows, X0, X1, Y0, Y1, ny: int) -> np.ndarray:
    """Each block's sums over its cells on the map, (..., planes): four look-ups of the summed-area ``table``
    (B, (X + 1)(Y + 1), planes) at its corners (the clipped first cells ``X0``, ``Y0`` and one past the last
    ``X1``, ``Y1``), gathered at once; ``rows`` picks each block's copy."""
    corners = np.stack([X1 * (ny + 1) + Y1, X0 * (ny + 1) + Y1, X1 * (ny + 1) + Y0, X0 * (ny + 1) + Y0])
    got = table[rows, corners]
    return got[0] - got[1] - got[2] + got[3]


def map_table(core) -> np.ndarray:
    """The summed-area tables of a core's map planes, (n_copies, (N_x + 1)(N_y + 1), planes): what the ego
    observation and the team map both read (computed once a step for both)."""
    return _integral(_map_planes(core)).reshape(core.n_copies, -1, len(PLANES))


def team_map(core, layout: EgoLayout, table: np.ndarray | None = None) -> np.ndarray:
    """The team's map on one canvas, (n_copies, ``layout.team_size``) float32: the whole map in ``canvas ×
    canvas`` blocks of s × s cells, s = ⌈longer side / canvas⌉, centred on the map; per block the means of
    TEAM_PLANES (``uavs``: the share of the team in the block), then the team's scalars. A centralized critic's
    input of one shape for any team and map, blind to the UAVs' order
    (docs/environment.md, "The ego observation")."""
    B, U, nx, ny, K = core.n_copies, core.n_uavs, core.nx, core.ny, layout.canvas
    P = len(TEAM_PLANES)
    s = -(-max(nx, ny) // K)
    table = map_table(core) if table is None else table
    x0 = np.arange(K) * s + (nx - K * s) // 2  # the blocks' first cells, the canvas centred on the map
    y0 = np.arange(K) * s + (ny - K * s) // 2
    X0, X1 = np.clip(x0, 0, nx)[:, None], np.clip(x0 + s, 0, nx)[:, None]
    Y0, Y1 = np.clip(y0, 0, ny)[None, :], np.clip(y0 + s, 0, ny)[None, :]
    rows = np.arange(B)[:, None, None]
    sums = _block_sums(table, rows, X0[None], X1[None], Y0[None], Y1[None], ny).transpose(0, 3, 1, 2)  # (B, P, K, K)
    planes = np.empty((B, P, K, K), dtype=np.float32)
    planes[:, :-1] = sums[:, :-1] / (s * s)
    planes[:, -1] = sums[:, -1] / U
    np.clip(planes, 0.0, 1.0, out=planes)  # the tables' differences are off by rounding
    return np.concatenate([planes.reshape(B, -1), _scalars(core)], axis=1)


def plan_features(plan, disc_cells: int) -> np.ndarray:
    """The plan part of the ego observation, (n_copies, n_uavs, 27) float32, from a core's
    :class:`~sb3_mets.envs.team_plan.TeamPlan` (``disc_cells``: the cells of a sensor footprint, the most bits a
    move can gain)."""
    move = np.eye(9, dtype=np.float32)[plan.moves]
    return np.concatenate([plan.gain / disc_cells, np.minimum(plan.distance / 40.0, 1.0), move], axis=2).astype(np.float32)


def ego_observations(core, layout: EgoLayout, table: np.ndarray | None = None) -> np.ndarray:
    """The ego observation of every UAV of ``core`` (a :class:`~sb3_mets.envs.core.METSCore`), (n_copies, n_uavs,
    ``layout.size``) float32, in the parts of :class:`EgoLayout`."""
    B, U, nx, ny = core.n_copies, core.n_uavs, core.nx, core.ny
    K, S, P = layout.canvas, len(layout.scales), len(PLANES)
    table = map_table(core) if table is None else table  # (B, (X + 1)(Y + 1), P)
    scales = np.array(layout.scales)
    first = (np.arange(K) - K // 2) * scales[:, None] - scales[:, None] // 2  # (S, K) each block's first cell offset
    # the blocks' first cells, and one past their last, clipped to the map: (B, U, S, K)
    x0 = core.uav_xy[..., 0, None, None] + first
    y0 = core.uav_xy[..., 1, None, None] + first
    X0, X1 = np.clip(x0, 0, nx)[..., :, None], np.clip(x0 + scales[:, None], 0, nx)[..., :, None]
    Y0, Y1 = np.clip(y0, 0, ny)[..., None, :], np.clip(y0 + scales[:, None], 0, ny)[..., None, :]
    rows = np.arange(B)[:, None, None, None, None]
    sums = _block_sums(table, rows, X0, X1, Y0, Y1, ny).transpose(0, 1, 2, 5, 3, 4)  # (B, U, S, P, K, K)
    teammates = PLANES.index("teammates")
    sums[:, :, :, teammates, K // 2, K // 2] -= 1.0  # the UAV itself, always in its centre block
    out = np.empty((B, U, S, P, K, K), dtype=np.float32)
    out[:, :, :, :teammates] = sums[:, :, :, :teammates] / (scales * scales)[:, None, None, None]
    out[:, :, :, teammates] = sums[:, :, :, teammates] > 0.5
    np.clip(out, 0.0, 1.0, out=out)  # the tables' differences are off by rounding (-1e-17 for an empty block)
    scalars = _scalars(core)
    rank = np.broadcast_to((np.arange(U) / max(U - 1, 1)).astype(np.float32)[None, :, None], (B, U, 1))
    team = np.broadcast_to(scalars[:, None, :], (B, U, len(SCALARS) - 1))
    parts = [out.reshape(B, U, -1), team, rank]
    if layout.plan:
        parts.append(plan_features(core.team_plan(), core.geometry.scan_disc.shape[1]))
    if layout.escape:
        parts.append(core.escape_cue.features(core.t, core.uav_cell))
    return np.concatenate(parts, axis=2)
