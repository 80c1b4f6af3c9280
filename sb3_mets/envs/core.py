"""The METS simulation core, batched over a leading axis of env copies.

One :class:`METSCore` holds ``n_copies`` independent scenarios in arrays shaped ``(n_copies, ...)`` and
steps them all at once, in the six phases of SPEC §2. Each copy draws from its own seeded generator,
always the same number of values per step, so a copy's trajectory depends only on its seed and its
actions, whatever the batch around it. The PettingZoo env is a view of a one-copy core; the native
VecEnv exposes a many-copy core. This module knows nothing of PettingZoo, Gymnasium or SB3.

Cells are addressed by a flat index ``x * N_y + y``. Every per-cell array has one extra "sink" column at
index ``N_x * N_y``: neighbourhood tables map off-map cells there, so disc and window look-ups need no
masks (the sink is never counted, and reads as an obstacle in the LSFV).
"""

from __future__ import annotations

import numpy as np

from sb3_mets.envs.belief import entropy
from sb3_mets.envs.config import METSConfig

__all__ = ["METSCore", "CopyViews", "CopyView", "ACTION_DELTAS", "ACTION_NAMES", "STATIONARY", "ESCAPING", "METRIC_KEYS"]

#: Fig. 3's nine moves in index order; "up" is +y.
ACTION_NAMES = ("left-up", "up", "right-up", "left-down", "down", "right-down", "left", "right", "stay")
ACTION_DELTAS = np.array([(-1, 1), (0, 1), (1, 1), (-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (0, 0)], dtype=np.int64)
#: the eight escape directions of a target (the eight moves)
ESCAPE_DELTAS = ACTION_DELTAS[:8]

STATIONARY, ESCAPING = 0, 1

#: episode metrics of SPEC §4, in the order they are reported
METRIC_KEYS = (
    "episode_reward",
    "coverage_rate",
    "collisions",
    "first_searches",
    "searches_again",
    "repeat_ratio",
    "false_alarms",
    "length",
)


def _offsets_disc(radius: float) -> np.ndarray:
    r = int(np.floor(radius))
    return np.array([(dx, dy) for dx in range(-r, r + 1) for dy in range(-r, r + 1) if dx * dx + dy * dy <= radius**2 + 1e-9])


def _offsets_square(half: int) -> np.ndarray:
    return np.array([(dx, dy) for dx in range(-half, half + 1) for dy in range(-half, half + 1)])


def _neighbour_table(nx: int, ny: int, offsets: np.ndarray) -> np.ndarray:
    """For every cell, the flat indices of ``cell + offset`` (the sink ``nx * ny`` where off the map)."""
    xs, ys = np.divmod(np.arange(nx * ny), ny)
    px = xs[:, None] + offsets[None, :, 0]
    py = ys[:, None] + offsets[None, :, 1]
    inside = (px >= 0) & (px < nx) & (py >= 0) & (py < ny)
    return np.where(inside, px * ny + py, nx * ny).astype(np.intp)


def zone_matrix(nx: int, ny: int) -> np.ndarray:
    """The GCLA global TEPM convolution (§3.2.2, Fig. 6) as a (cells, 9) averaging matrix.

    The map is split into a 3 × 3 partition (``np.array_split`` sizes along each axis); column k is the
    mean over the zone in the direction of action k (the centre zone for "stay").
    """
    xbin = np.concatenate([np.full(len(a), i) for i, a in enumerate(np.array_split(np.arange(nx), 3))])
    ybin = np.concatenate([np.full(len(a), i) for i, a in enumerate(np.array_split(np.arange(ny), 3))])
    # zone (column, row) of each action: x bin from the action's dx, y bin from its dy
    m = np.zeros((nx * ny, 9))
    for k, (dx, dy) in enumerate(ACTION_DELTAS):
        inzone = (xbin[:, None] == dx + 1) & (ybin[None, :] == dy + 1)
        m[inzone.ravel(), k] = 1.0 / inzone.sum()
    return m


def check_actions(actions, shape: tuple[int, ...], meaning: str) -> np.ndarray:
    """``actions`` as an integer array of ``shape``, or a ValueError naming what is wrong and what is allowed."""
    a = np.asarray(actions)
    if a.dtype.kind in "iu" and a.shape == shape and a.min() >= 0 and a.max() <= 8:
        return a  # the common case, checked in three reductions
    if a.shape != shape:
        raise ValueError(f"actions of shape {a.shape} are invalid; allowed: shape {shape} {meaning}.")
    if a.dtype.kind not in "iu":
        if a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all(a == np.round(a)):
            a = a.astype(np.int64)
        else:
            raise ValueError(f"actions of dtype {a.dtype} are invalid; allowed: integers 0..8 (Fig. 3's moves).")
    if a.size and (a.min() < 0 or a.max() > 8):
        bad = a[(a < 0) | (a > 8)].ravel()[0]
        raise ValueError(f"action {bad} is invalid; allowed: integers 0..8 ({', '.join(ACTION_NAMES)}).")
    return a.astype(np.intp, copy=False)


class METSCore:
    """``n_copies`` METS scenarios stepped together (SPEC §1–§4).

    :param config: the scenario
    :param n_copies: number of independent copies (the leading axis of every array)
    """

    def __init__(self, config: METSConfig, n_copies: int = 1) -> None:
        if not isinstance(n_copies, (int, np.integer)) or n_copies < 1:
            raise ValueError(f"n_copies={n_copies!r} is invalid; allowed: an integer >= 1.")
        self.config = cfg = config
        self.n_copies = B = int(n_copies)
        self.nx, self.ny = nx, ny = cfg.grid_size
        self.n_cells = C = nx * ny
        self.n_uavs, self.n_targets = U, T = cfg.n_uavs, cfg.n_targets

        disc = _offsets_disc(cfg.detect_radius)
        self._disc_table = _neighbour_table(nx, ny, disc)  # (C, D) scan footprint (Eq. 2 cells)
        self._win_table = _neighbour_table(nx, ny, _offsets_square(cfg.obstacle_radius))  # (C, W) LSFV
        self._dsafe_table = _neighbour_table(nx, ny, _offsets_disc(cfg.d_safe))  # (C, S) Eq. 5 / Eq. 14
        self._alert_table = _neighbour_table(nx, ny, _offsets_disc(cfg.target_alert_radius))  # targets' alert
        self._ascent_table = _neighbour_table(nx, ny, _offsets_square(cfg.escape_cells))  # Eq. 15 area
        self._win_table_ext = np.vstack([self._win_table, np.full((1, self._win_table.shape[1]), C)])  # + sink row
        self.disc_size = self._disc_table.shape[1]
        self.window_size = self._win_table.shape[1]
        self._zones = zone_matrix(nx, ny)
        self._n_draws = U * self.disc_size + 2 * T  # values each copy draws per step
        self._rows = np.arange(B)[:, None]
        self._others = np.array([[j for j in range(U) if j != i] for i in range(U)], dtype=np.intp).reshape(U, U - 1)
        self._base_cell = cfg.base[0] * ny + cfg.base[1]
        bx, by = cfg.base
        xs_all, ys_all = np.divmod(np.arange(C), ny)
        self._placeable = np.flatnonzero((np.abs(xs_all - bx) > 1) | (np.abs(ys_all - by) > 1))
        self._cell_xy = np.stack([xs_all, ys_all], axis=1).astype(np.int64)
        self._cell_xy_ext = np.vstack([self._cell_xy, [[-(10**6), -(10**6)]]])  # the sink: far from everything
        # next cell for every (cell, action), clipped at the border (Eq. 4)
        mx = np.clip(xs_all[:, None] + ACTION_DELTAS[None, :, 0], 0, nx - 1)
        my = np.clip(ys_all[:, None] + ACTION_DELTAS[None, :, 1], 0, ny - 1)
        self._move_table = (mx * ny + my).astype(np.int64)
        self._row_offset = (np.arange(B) * (C + 1))[:, None, None]
        self._zeros_int = np.zeros(B, dtype=np.int64)
        p = cfg.sensor_p
        self._lr_pos, self._lr_neg = (p / (1 - p), (1 - p) / p) if 1e-9 < p < 1 - 1e-9 else (np.nan, np.nan)
        w1, w2, w3 = cfg.reward_weights
        self._reward_coef = (w1 * cfg.r_first, w1 * cfg.r_again, w2, w3 * cfg.r_collision)
        inv = 1.0 / np.array([max(nx - 1, 1), max(ny - 1, 1)] * U, dtype=np.float64)
        self._loc_inv = inv
        # observation tail: own cell, then the others in agent order, as columns of the (B, 2U) cell array
        self._loc_index = np.array(
            [[2 * i, 2 * i + 1] + [c for j in self._others[i] for c in (2 * j, 2 * j + 1)] for i in range(U)], dtype=np.intp
        )
        lo, hi = cfg.belief_clip
        self._clip = (lo, hi)

        # state (allocated once; reset() fills it)
        self.belief = np.full((B, C + 1), cfg.prior)
        # the belief as the observations carry it (float32), kept in step with ``belief`` where it changes
        # rather than converted whole for every observation
        self.belief32 = self.belief.astype(np.float32)
        self._near_uav = np.zeros(B * (C + 1), dtype=bool)  # scratch of _targets_react, kept False
        self.entropy_map = np.zeros((B, C + 1))
        # what the LSFV shows per cell (float32): H(b), or -1 for known obstacles and off the map; kept on a map
        # padded by the LSFV radius (at least 1) with -1, so that each UAV's window is a slice (observations())
        r = cfg.obstacle_radius
        self._pad = p = max(r, 1)
        px, py = nx + 2 * p, ny + 2 * p
        self.lsfv_padded = np.full((B, px, py), -1.0, dtype=np.float32)
        xs_p, ys_p = np.divmod(np.arange(C), ny)
        self._pad_of = np.append((xs_p + p) * py + ys_p + p, 0).astype(np.intp)  # cell -> padded index; sink -> a border
        self._pad_stride = px * py
        self._pad_offset = (np.arange(B) * self._pad_stride)[:, None, None]
        self._disc_pad_table = self._pad_of[self._disc_table]  # (C, D) the scan discs, in padded indices
        self._goal_count = np.zeros(B * (C + 1), dtype=np.int32)  # scratch of _move_targets, kept at zero
        self.obstacle_cells = np.full((B, cfg.n_obstacles), C, dtype=np.int64)  # padded with the sink
        words = max(1, (cfg.n_obstacles + 63) // 64)
        self._view_bits = np.zeros((B, C + 1, words), dtype=np.uint64)  # see _discover_obstacles
        self._unknown_bits = np.zeros((B, words), dtype=np.uint64)
        self.true_obstacles = np.zeros((B, C + 1), dtype=bool)
        self.known_obstacles = np.zeros((B, C + 1), dtype=bool)
        self.collide = np.zeros((B, C + 1), dtype=bool)
        self.scanned = np.zeros((B, C + 1), dtype=bool)
        self.scanned_now = np.zeros((B, C + 1), dtype=bool)  # scanned in the current step
        self.above = np.zeros((B, C + 1), dtype=bool)
        self.target_at = np.full((B, C + 1), -1, dtype=np.int64)  # which target stands in a cell (-1: none)
        self.report_prob = np.full((B, C + 1), 1.0 - cfg.sensor_p)  # P(scan says "target") per cell
        # near p = 0 or 1 the likelihood ratio over/underflows: use the guarded form of Eq. 2 there
        self._degenerate_sensor = not 1e-9 < cfg.sensor_p < 1.0 - 1e-9
        self.uav_xy = np.zeros((B, U, 2), dtype=np.int64)
        self.uav_cell = np.zeros((B, U), dtype=np.int64)
        self.target_xy = np.zeros((B, T, 2), dtype=np.int64)
        self.target_cell = np.zeros((B, T), dtype=np.int64)
        self.target_state = np.zeros((B, T), dtype=np.int64)
        self.escape_left = np.zeros((B, T), dtype=np.int64)
        self.attempts_left = np.zeros((B, T), dtype=np.int64)
        self.escape_moving = np.zeros((B, T), dtype=bool)
        self.escape_dir = np.zeros((B, T, 2), dtype=np.int64)
        self.found = np.zeros((B, T), dtype=bool)
        self.first_search_step = np.zeros((B, T), dtype=np.int64)
        self.first_search_cell = np.zeros((B, T), dtype=np.int64)
        self.last_search_cell = np.full((B, T), -1, dtype=np.int64)
        self.awaiting_research = np.zeros((B, T), dtype=bool)
        self.t = np.zeros(B, dtype=np.int64)
        self.total_entropy = np.zeros(B)
        # episode accumulators
        self.ep_reward = np.zeros(B)
        self.ep_collisions = np.zeros(B, dtype=np.int64)
        self.ep_first = np.zeros(B, dtype=np.int64)
        self.ep_again = np.zeros(B, dtype=np.int64)
        self.ep_false = np.zeros(B, dtype=np.int64)
        # the last step's per-copy events (for infos and tests)
        self.step_first = np.zeros(B, dtype=np.int64)
        self.step_again = np.zeros(B, dtype=np.int64)
        self.step_false = np.zeros(B, dtype=np.int64)
        self.step_collisions = np.zeros((B, U), dtype=bool)
        self.step_info_gain = np.zeros(B)
        # per-step draws come in chunks of up to 64 steps per copy (see _next_draws)
        self._chunk_steps = max(1, min(cfg.max_steps, 64))
        self._chunk = np.empty((B, self._chunk_steps, self._n_draws))
        self._chunk_pos = np.full(B, self._chunk_steps, dtype=np.intp)  # next step's row; K: none drawn
        self.rngs = [np.random.default_rng() for _ in range(B)]
        self._make_views()

    @property
    def rngs(self) -> list:
        """The copies' generators (``np.random.Generator``; anything with ``random(out=...)`` for tests)."""
        return self._rngs

    @rngs.setter
    def rngs(self, generators: list) -> None:
        self._rngs = list(generators)
        self._chunk_pos[:] = self._chunk_steps
        # chunked draws need a bit generator that can be advanced (PCG64, the default, can)
        self._chunked = all(isinstance(g, np.random.Generator) and hasattr(g.bit_generator, "advance") for g in self._rngs)

    def _next_draws(self) -> np.ndarray:
        """This step's uniform draws, (n_copies, values per step).

        One ``random`` call per copy and step costs about 1 µs each, a quarter of a 256-copy step, so each
        copy draws up to 64 steps' values at once: the same stream as step-by-step calls (a double takes
        one 64-bit output of the generator), hence the same trajectories. A reset before the chunk is used
        up rewinds the generator to just after the values used (:meth:`_rewind`), so that the layout draws
        come from the same place in the stream as if each step had drawn its own values.
        """
        if not self._chunked:  # a generator that cannot be rewound (a test's fixed draws): draw per step
            draws = np.empty((self.n_copies, self._n_draws))
            for i, g in enumerate(self._rngs):
                g.random(out=draws[i])
            return draws
        pos, K = self._chunk_pos, self._chunk_steps
        aligned = self.n_copies == 1 or (pos == pos[0]).all()  # copies reset together, as in the native VecEnv
        if pos[0] >= K or not aligned:
            for i in np.flatnonzero(pos >= K):
                self._rngs[i].random(out=self._chunk[i])
                pos[i] = 0
        # aligned copies share a row: a view then, not a gather
        draws = self._chunk[:, pos[0]] if aligned else self._chunk[self._rows[:, 0], pos]
        pos += 1
        return draws

    def _rewind(self, idx: np.ndarray) -> None:
        """Put the generators of copies ``idx`` just after the values their steps used, dropping the rest of
        their chunks (see :meth:`_next_draws`)."""
        if not self._chunked:
            return
        K, pos = self._chunk_steps, self._chunk_pos
        for i in idx:
            if pos[i] < K:  # back over the unused rest of the chunk (PCG64 steps backwards as well)
                bits = self._rngs[i].bit_generator
                before = bits.state
                bits.advance(-int(K - pos[i]) * self._n_draws)
                if "has_uint32" in before:  # advance() drops the buffered 32-bit half, which doubles never use
                    state = bits.state
                    state["has_uint32"], state["uinteger"] = before["has_uint32"], before["uinteger"]
                    bits.state = state
            pos[i] = K

    def _make_views(self) -> None:
        """Flat views (``*_flat``) of the per-cell arrays (see step()); rebuilt after unpickling, which would
        split them from their arrays."""
        self._belief_flat = self.belief.reshape(-1)
        self._belief32_flat = self.belief32.reshape(-1)
        self._lsfv_flat = self.lsfv_padded.reshape(-1)
        p, r, (nx, ny) = self._pad, self.config.obstacle_radius, self.config.grid_size
        self._lsfv_interior = self.lsfv_padded[:, p : p + nx, p : p + ny]
        # every (2r+1)^2 window of the padded map, by its centre cell: windows[b, x, y] is the LSFV at (x, y)
        self._lsfv_windows = np.lib.stride_tricks.sliding_window_view(self.lsfv_padded, (2 * r + 1,) * 2, axis=(1, 2))[
            :, p - r :, p - r :
        ]
        self._above_flat = self.above.reshape(-1)
        self._target_at_flat = self.target_at.reshape(-1)
        self._entropy_flat = self.entropy_map.reshape(-1)
        self._known_flat = self.known_obstacles.reshape(-1)
        self._collide_flat = self.collide.reshape(-1)
        self._scanned_flat = self.scanned.reshape(-1)
        self._scanned_now_flat = self.scanned_now.reshape(-1)
        self._report_flat = self.report_prob.reshape(-1)
        self._true_obstacles_flat = self.true_obstacles.reshape(-1)
        self._view_bits_flat = self._view_bits.reshape(-1, self._view_bits.shape[-1])

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if not k.endswith("_flat")}  # views: rebuilt on load

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._make_views()

    # ------------------------------------------------------------------ seeding and reset
    def seed(self, seeds) -> None:
        """Give every copy a fresh generator. ``seeds``: one int (copy i gets ``seed + i``), a list, or None."""
        if seeds is None or isinstance(seeds, (int, np.integer)):
            base = None if seeds is None else int(seeds)
            seeds = [None if base is None else base + i for i in range(self.n_copies)]
        if len(seeds) != self.n_copies:
            raise ValueError(f"seed: got {len(seeds)} seeds for {self.n_copies} copies; allowed: one int or one per copy.")
        self.rngs = [np.random.default_rng(s) for s in seeds]

    def reset(self, indices=None) -> None:
        """Start new episodes in the given copies (all when None), drawing layouts from their generators."""
        cfg, C = self.config, self.n_cells
        idx = np.arange(self.n_copies) if indices is None else np.atleast_1d(np.asarray(indices, dtype=np.intp))
        n_obs, T = cfg.n_obstacles, cfg.n_targets
        self._rewind(idx)
        layout = np.stack([self.rngs[i].choice(self._placeable, size=n_obs + T, replace=False) for i in idx])
        self._set_obstacles(idx, layout[:, :n_obs])
        tgt_cells = layout[:, n_obs:]
        self.target_cell[idx] = tgt_cells
        self.target_xy[idx] = self._cell_xy[tgt_cells]
        self.target_at[idx] = -1
        self.target_at[idx[:, None], tgt_cells] = np.arange(T)[None, :]
        self.belief[idx] = cfg.prior
        self.belief32[idx] = cfg.prior
        self.entropy_map[idx] = float(entropy(np.float64(cfg.prior)))
        self.total_entropy[idx] = self.entropy_map[idx, :C].sum(axis=1)
        self.scanned[idx] = False
        self.scanned_now[idx] = False
        self.above[idx] = self.belief[idx] > cfg.confirm_threshold
        self.uav_xy[idx] = cfg.base
        self.uav_cell[idx] = self._base_cell
        self.target_state[idx] = STATIONARY
        self.escape_left[idx] = 0
        self.attempts_left[idx] = cfg.escape_attempts
        self.escape_moving[idx] = False
        self.escape_dir[idx] = 0
        self.found[idx] = False
        self.first_search_step[idx] = 0
        self.first_search_cell[idx] = 0
        self.last_search_cell[idx] = -1
        self.awaiting_research[idx] = False
        self.t[idx] = 0
        for arr in (self.ep_reward, self.ep_collisions, self.ep_first, self.ep_again, self.ep_false):
            arr[idx] = 0
        # obstacles inside the base's LSFV window are known from the start; nothing is scanned
        win = self._win_table[self._base_cell]
        self.known_obstacles[idx] = False
        self.known_obstacles[idx[:, None], win[None, :]] = self.true_obstacles[idx[:, None], win[None, :]]
        self.known_obstacles[idx, C] = True
        self._update_report_prob(idx)
        self._update_obstacle_views(idx)

    def place(self, i: int, *, obstacles=None, targets=None, uavs=None) -> None:
        """Lay out copy ``i`` by hand (for crafted scenarios, tests and tools), after :meth:`reset`.

        :param obstacles: (x, y) cells of the obstacles, or None to keep them
        :param targets: (x, y) cells of the targets (``n_targets`` of them, on free distinct cells), or None
        :param uavs: (x, y) cells of the UAVs (``n_uavs`` of them), or None
        Targets become STATIONARY with all their escape attempts; the known obstacles are those inside the
        UAVs' LSFV windows; the belief map, scans and metrics are left as they are.
        """
        cfg, C, ny = self.config, self.n_cells, self.ny

        def cells_of(name, xy, count=None):
            xy = np.asarray(xy, dtype=np.int64).reshape(-1, 2)
            if count is not None and len(xy) != count:
                raise ValueError(f"place: {name} needs {count} cells, got {len(xy)}.")
            if len(xy) and ((xy < 0).any() or (xy[:, 0] >= self.nx).any() or (xy[:, 1] >= ny).any()):
                raise ValueError(f"place: {name} {xy.tolist()} has a cell off the {self.nx}x{ny} grid.")
            return xy, xy[:, 0] * ny + xy[:, 1]

        if obstacles is not None:
            _, ocells = cells_of("obstacles", obstacles)
            self._set_obstacles(np.array([i]), ocells[None, :])
        if targets is not None:
            txy, tcells = cells_of("targets", targets, self.n_targets)
            if len(set(tcells.tolist())) != len(tcells) or self.true_obstacles[i, tcells].any():
                raise ValueError("place: targets must stand on distinct cells without obstacles.")
            self.target_xy[i], self.target_cell[i] = txy, tcells
            self.target_at[i] = -1
            self.target_at[i, tcells] = np.arange(self.n_targets)
            self.target_state[i] = STATIONARY
            self.escape_left[i] = 0
            self.attempts_left[i] = cfg.escape_attempts
        if uavs is not None:
            uxy, ucells = cells_of("uavs", uavs, self.n_uavs)
            self.uav_xy[i], self.uav_cell[i] = uxy, ucells
        win = self._win_table[self.uav_cell[i]].ravel()
        self.known_obstacles[i] = False
        self.known_obstacles[i, win] = self.true_obstacles[i, win]
        self.known_obstacles[i, C] = True
        self._update_report_prob(np.array([i]))
        self._update_obstacle_views(np.array([i]))

    # ------------------------------------------------------------------ one step
    def check_actions(self, actions) -> np.ndarray:
        """Validate a batch of actions, shape (n_copies, n_uavs), integers in [0, 8]; returns an int array."""
        return check_actions(actions, (self.n_copies, self.n_uavs), "(copies, UAVs)")

    def step(self, actions) -> tuple[np.ndarray, np.ndarray]:
        """Advance every copy one step. Returns (reward (n_copies,), done (n_copies,)); done = truncated."""
        a = self.check_actions(actions)
        cfg, C = self.config, self.n_cells
        draws = self._next_draws()
        self.t += 1
        # Per-cell arrays are addressed through flat views (copy i's cell c is i * (C + 1) + c): 1-D fancy
        # indexing costs much less than 2-D, and this runs every step.
        off = self._row_offset  # (B, 1, 1)

        # 1. move, clipped at the border (Eq. 4); collisions with the true obstacles (Eq. 14)
        self.uav_cell = cell = self._move_table[self.uav_cell, a]
        self.uav_xy = self._cell_xy[cell]
        coll = self._collide_flat[cell + off[:, 0]]

        # 2. GCLA local ascent (Eq. 15), before the scans
        ascended = cfg.gcla and cfg.ascent_steps > 0 and self._ascent()

        # 3. scans (Eq. 2), UAV by UAV so that two UAVs over a cell give two updates
        D = self.disc_size
        cells = self._disc_table[cell] + off  # (B, U, D) flat indices
        z = draws[:, : self.n_uavs * D].reshape(cells.shape) < self._report_flat[cells]
        lo, hi = self._clip
        bflat = self._belief_flat
        if self._degenerate_sensor:  # p at 0 or 1: an impossible report leaves b as it is
            ps = np.where(z, cfg.sensor_p, 1.0 - cfg.sensor_p)
            for u in range(self.n_uavs):
                idx = cells[:, u]
                bb = bflat[idx]
                num = ps[:, u] * bb
                den = num + (1.0 - ps[:, u]) * (1.0 - bb)
                post = np.divide(num, den, out=bb.copy(), where=den > 0)
                bflat[idx] = np.minimum(np.maximum(post, lo, out=post), hi, out=post)
        else:  # Eq. 2 as a likelihood ratio: b' = LR b / (LR b + 1 - b)
            lr = np.where(z, self._lr_pos, self._lr_neg)
            for u in range(self.n_uavs):
                idx = cells[:, u]
                bb = bflat[idx]
                num = lr[:, u] * bb
                post = num / (num + (1.0 - bb))
                bflat[idx] = np.minimum(np.maximum(post, lo, out=post), hi, out=post)
        # obstacles within a UAV's LSFV window become known to all
        self._discover_obstacles()
        flat = cells.reshape(-1)
        scanned_b = bflat[flat]
        self._belief32_flat[flat] = scanned_b
        h = entropy(scanned_b)
        self._entropy_flat[flat] = h
        self._lsfv_flat[(self._disc_pad_table[cell] + self._pad_offset).reshape(-1)] = np.where(
            self._known_flat[flat], -1.0, h
        )
        new_total = self.entropy_map[:, :C].sum(axis=1)
        info_gain = self.total_entropy - new_total  # J_E, Eq. 13
        self.total_entropy = new_total
        self._scanned_flat[flat] = True
        now = self.scanned_now
        now.fill(False)
        self._scanned_now_flat[flat] = True

        # 4. events: first search, search again, false alarm (Eq. 11), on cells scanned this step
        eps = cfg.confirm_threshold
        tflat = self.target_cell + off[:, 0]
        seen = (bflat[tflat] > eps) & self._scanned_now_flat[tflat]
        if seen.any():
            first = seen & ~self.found
            again = seen & self.found & self.awaiting_research
            tc = self.target_cell
            self.found |= first
            self.first_search_step = np.where(first, self.t[:, None], self.first_search_step)
            self.first_search_cell = np.where(first, tc, self.first_search_cell)
            hit = first | again
            self.last_search_cell = np.where(hit, tc, self.last_search_cell)
            self.awaiting_research &= ~hit
            n_first, n_again = first.sum(1), again.sum(1)
        else:
            n_first = n_again = self._zeros_int
        n_false = self._false_alarms(flat, ascended)

        # 5. targets react (escape state machine)
        self._targets_react(draws[:, self.n_uavs * D :])

        # 6. shared reward, Eq. 10 (constants folded: w1 r_t1, w1 r_t2, w2, w3 r_c)
        n_coll = coll.sum(1)
        k1, k2, k3, k4 = self._reward_coef
        reward = k1 * n_first + k2 * n_again + k3 * info_gain + k4 * n_coll

        self.step_first, self.step_again, self.step_false = n_first, n_again, n_false
        self.step_collisions, self.step_info_gain = coll, info_gain
        self.ep_reward += reward
        self.ep_collisions += n_coll
        self.ep_first += n_first
        self.ep_again += n_again
        self.ep_false += n_false
        return reward, self.t >= cfg.max_steps

    def _ascent(self) -> None:
        """Eq. 15: raise the uncertainty around each first-searched target for ``ascent_steps`` steps."""
        cfg, C = self.config, self.n_cells
        k = self.t[:, None] - self.first_search_step  # steps since the first search
        active = self.found & (k >= 1) & (k <= cfg.ascent_steps)
        if not active.any():
            return False
        lo, hi = self._clip
        for j in np.flatnonzero(active.any(axis=0)):  # targets in index order; copies batched
            rows = np.flatnonzero(active[:, j])
            area = self._ascent_table[self.first_search_cell[rows, j]]
            r2 = rows[:, None]
            factor = np.exp(-cfg.ascent_rate * k[rows, j])[:, None]
            self.belief[r2, area] = np.minimum(np.maximum(cfg.p_max + self.belief[r2, area] * factor, lo), hi)
        self.belief32[:] = self.belief
        self.entropy_map[:] = entropy(self.belief)
        self.total_entropy = self.entropy_map[:, :C].sum(axis=1)
        self._set_lsfv(slice(None))
        return True

    def _set_obstacles(self, idx: np.ndarray, cells: np.ndarray) -> None:
        """Put obstacles on ``cells`` (k, n) of copies ``idx`` (k,), with the maps derived from them."""
        C = self.n_cells
        rows = idx[:, None, None]
        self.true_obstacles[idx] = False
        self.true_obstacles[idx[:, None], cells] = True
        self.true_obstacles[idx, C] = True  # the sink (off the map) reads as an obstacle in the LSFV
        # the neighbourhoods are symmetric: a cell is within d_safe of (sees) an obstacle iff the obstacle's
        # d_safe disc (LSFV window) holds the cell; off-map neighbours map to the sink, cleared after
        self.collide[idx] = False
        self.collide[rows, self._dsafe_table[cells]] = True  # Eq. 5
        self.collide[idx, C] = False
        if cells.shape[1] > self.obstacle_cells.shape[1]:  # place() may lay more obstacles than configured
            grown = np.full((self.n_copies, cells.shape[1]), C, dtype=np.int64)
            grown[:, : self.obstacle_cells.shape[1]] = self.obstacle_cells
            self.obstacle_cells = grown
        self.obstacle_cells[idx] = C
        self.obstacle_cells[idx[:, None], np.arange(cells.shape[1])[None, :]] = cells
        K = self.obstacle_cells.shape[1]
        words = max(1, (K + 63) // 64)
        if self._view_bits.shape[-1] != words:  # place() laid more obstacles than the masks hold
            self._view_bits = np.zeros((self.n_copies, C + 1, words), dtype=np.uint64)
            self._unknown_bits = np.zeros((self.n_copies, words), dtype=np.uint64)
            self._make_views()
        self._view_bits[idx] = 0
        rows = (idx * (C + 1))[:, None]
        for k in range(K):  # obstacle k's bit in every cell of its window (the padding's: the sink only)
            word = self._view_bits_flat[:, k // 64]  # 1-D views: far cheaper to index than the 3-D array
            word[(self._win_table_ext[self.obstacle_cells[idx, k]] + rows).ravel()] |= np.uint64(1 << (k % 64))
        self._view_bits[idx, C] = 0

    def _false_alarms(self, flat: np.ndarray, ascended: bool) -> np.ndarray:
        """Per copy: cells without a target, scanned this step, with b > ε now and b <= ε at the step's start.

        Beliefs change only where scanned, unless the GCLA ascent ran: then the whole map is compared.
        """
        C, eps = self.n_cells, self.config.confirm_threshold
        if ascended:
            above = self.belief > eps
            rise = above & ~self.above & self.scanned_now & (self.target_at < 0)
            rise[:, C] = False
            self.above[...] = above
            return rise.sum(1)
        now_above = self._belief_flat[flat] > eps
        risen = flat[now_above & ~self._above_flat[flat]]
        self._above_flat[flat] = now_above  # a cell listed twice has one belief: the same value twice
        if not risen.size:
            return self._zeros_int
        risen = risen[(self._target_at_flat[risen] < 0) & (risen % (C + 1) != C)]
        if risen.size > 1:  # distinct cells (np.unique costs several times this on a few values)
            risen.sort()
            risen = risen[np.concatenate(([True], risen[1:] != risen[:-1]))]
        return np.bincount(risen // (C + 1), minlength=self.n_copies)

    def _set_lsfv(self, idx) -> None:
        """The LSFV map of copies ``idx`` (an index array or a slice) from their entropy and known obstacles."""
        C = self.n_cells
        if not isinstance(idx, slice) and len(idx) == self.n_copies and (idx == np.arange(self.n_copies)).all():
            idx = slice(None)  # every copy (a reset of the native VecEnv): slices, not fancy indexing
        values = np.where(self.known_obstacles[idx, :C], -1.0, self.entropy_map[idx, :C])
        self._lsfv_interior[idx] = values.reshape(-1, self.nx, self.ny)

    def _update_obstacle_views(self, idx: np.ndarray) -> None:
        """The LSFV values of copies ``idx``: H(b), or -1 for known obstacles and the sink."""
        self._set_lsfv(idx)
        unknown = ~self.known_obstacles[idx[:, None], self.obstacle_cells[idx]]  # (n, K); the padding is known
        self._unknown_bits[idx] = _pack_bits(unknown, self._unknown_bits.shape[1])

    def _discover_obstacles(self) -> None:
        """Obstacles within the LSFV window of a UAV become known to all (SPEC §2 phase 3).

        Each cell holds a bit mask of the obstacles whose window holds it (:attr:`_view_bits`, one 64-bit word
        per 64 obstacles, made at reset), each copy a mask of its obstacles not yet known: a UAV finds
        ``mask(its cell) & unknown``. A few operations on (copies, UAVs) words, whatever the batch.
        """
        hits = _or_over_uavs(self._view_bits_flat[self.uav_cell + self._row_offset[:, 0]]) & self._unknown_bits
        if not hits.any():
            return
        rows = np.flatnonzero(hits.any(axis=1))
        bits = np.unpackbits(hits[rows].astype("<u8").view(np.uint8), axis=1, bitorder="little")
        r, k = np.nonzero(bits[:, : self.obstacle_cells.shape[1]])
        self._unknown_bits[rows] &= ~hits[rows]
        rows = rows[r]
        cells = self.obstacle_cells[rows, k]
        self.known_obstacles[rows, cells] = True
        self._lsfv_flat[rows * self._pad_stride + self._pad_of[cells]] = -1.0

    def _update_report_prob(self, idx=None) -> None:
        """P(report "target") per cell: p over a stationary target, escape_detect_prob over an escaping one
        (its false information, SPEC §2 phase 3), 1 - p over an empty cell."""
        cfg = self.config
        idx = np.arange(self.n_copies) if idx is None else idx
        q = np.full((len(idx), self.n_cells + 1), 1.0 - cfg.sensor_p)
        conceal = self.target_state[idx] == ESCAPING
        q[np.arange(len(idx))[:, None], self.target_cell[idx]] = np.where(conceal, cfg.escape_detect_prob, cfg.sensor_p)
        self.report_prob[idx] = q

    def _targets_react(self, draws: np.ndarray) -> None:
        """SPEC §2 phase 5: alerted stationary targets start one escape; escaping targets move on."""
        cfg, T = self.config, self.n_targets
        if T == 0:
            return
        near_uav = self._near_uav  # cells within n_t of a UAV, set for this look-up and cleared after it
        around = self._alert_table[self.uav_cell] + self._row_offset
        near_uav[around] = True
        alerted = near_uav[self.target_cell + self._row_offset[:, 0]]
        near_uav[around] = False
        start = alerted & (self.target_state == STATIONARY) & (self.attempts_left > 0)
        if start.any():
            sb, sj = np.nonzero(start)  # indices once: each boolean-mask assignment would search again
            self.target_state[sb, sj] = ESCAPING
            self.escape_left[sb, sj] = cfg.escape_cells
            self.attempts_left[sb, sj] -= 1
            self.escape_moving[sb, sj] = draws[sb, sj] < cfg.escape_move_prob
            direction = np.minimum((draws[sb, T + sj] * 8).astype(np.intp), 7)
            self.escape_dir[sb, sj] = ESCAPE_DELTAS[direction]
        esc = self.target_state == ESCAPING
        if not esc.any():
            return
        old_cells = self.target_cell.copy()
        movers = esc & self.escape_moving & (self.escape_left > 0)
        if movers.any():
            self._move_targets(movers)
        self.escape_left -= esc & (self.escape_left > 0)
        self.target_state[esc & (self.escape_left == 0)] = STATIONARY
        # the report probabilities follow the targets (old cells first: a target may move into one)
        rows = self._row_offset[:, 0]
        self._report_flat[old_cells + rows] = 1.0 - cfg.sensor_p
        self._report_flat[self.target_cell + rows] = np.where(
            self.target_state == ESCAPING, cfg.escape_detect_prob, cfg.sensor_p
        )

    def _move_targets(self, movers: np.ndarray) -> None:
        """Move the ``movers`` (n_copies, n_targets) one cell along their escape direction, one target at a
        time in index order: a move into the border, an obstacle or another target ends that escape.

        The order matters only where movers interact (one moving into a cell another leaves or enters).
        Those few are moved one at a time; every other mover is moved in one batched step, which gives
        the same result since no other target enters its old or new cell this step. The work is on the
        movers' (copy, target) pairs only: a few per hundred targets.
        """
        stride = self.n_cells + 1
        mb, mj = np.nonzero(movers)
        new = self.target_xy[mb, mj] + self.escape_dir[mb, mj]  # (k, 2)
        nx_, ny_ = new[:, 0], new[:, 1]
        inside = (nx_ >= 0) & (nx_ < self.nx) & (ny_ >= 0) & (ny_ < self.ny)
        goal = mb * stride + np.where(inside, nx_ * self.ny + ny_, self.n_cells)  # flat cell (the sink: off the map)
        occupant = self._target_at_flat[goal]  # the target now standing there (-1: none; the sink has none)
        occupied = occupant >= 0
        occupant_moves = occupied & movers[mb, np.maximum(occupant, 0)]
        # blocked whatever the order: off the map, an obstacle, or a target that does not move this step
        blocked = ~inside | self._true_obstacles_flat[goal] | (occupied & ~occupant_moves)
        self.escape_left[mb[blocked], mj[blocked]] = 0  # a blocked move ends the escape early
        free = ~blocked
        # a free mover interacts when another free mover has the same goal, or has its cell as goal (counted
        # per flat cell: a pairwise comparison costs more)
        fgoal = goal[free]
        count = self._goal_count
        np.add.at(count, fgoal, 1)
        own = mb[free] * stride + self.target_cell[mb[free], mj[free]]
        interacts = (count[fgoal] > 1) | (count[own] > 0) | occupant_moves[free]
        count[fgoal] = 0
        fb, fj, fnew = mb[free], mj[free], new[free]
        simple = ~interacts
        if simple.any():
            self._apply_moves(fb[simple], fj[simple], fnew[simple], fgoal[simple] - fb[simple] * stride)
        if interacts.any():  # the interacting few, in target order
            ib, ij, inew, igoal = fb[interacts], fj[interacts], fnew[interacts], fgoal[interacts]
            for j in np.unique(ij):
                sel = ij == j
                b, cells = ib[sel], igoal[sel] - ib[sel] * stride
                stop = self.target_at[b, cells] >= 0
                self.escape_left[b[stop], j] = 0
                go = ~stop
                if go.any():
                    self._apply_moves(b[go], np.full(int(go.sum()), j), inew[sel][go], cells[go])

    def _apply_moves(self, b: np.ndarray, j: np.ndarray, xy: np.ndarray, cells: np.ndarray) -> None:
        self.target_at[b, self.target_cell[b, j]] = -1
        self.target_xy[b, j] = xy
        self.target_cell[b, j] = cells
        self.target_at[b, cells] = j
        self.awaiting_research[b, j] |= self.found[b, j] & (cells != self.last_search_cell[b, j])

    # ------------------------------------------------------------------ observations (SPEC §3)
    def observations(self) -> np.ndarray:
        """Flat observation of every UAV, (n_copies, n_uavs, obs_size) float32 (Eq. 9; Eq. 16 with GCLA).

        Layout: belief map P'_t (cells, x-major), LSFV D_t ((2 n_o + 1)^2, dx-major: H(b), -1 for known
        obstacles and off-map cells), [GCLA zones C_t (9, action order)], own cell scaled to [0, 1],
        the other UAVs' cells scaled, in agent order, [the one-hot agent index when ``agent_id``].
        """
        B, U, C = self.n_copies, self.n_uavs, self.n_cells
        W = self.window_size
        out = np.empty((B, U, self.config.obs_size), dtype=np.float32)
        out[:, :, :C] = self.belief32[:, None, :C]
        # each UAV's window, a slice of the padded LSFV map (one strided copy, no index arrays)
        out[:, :, C : C + W] = self._lsfv_windows[self._rows, self.uav_xy[..., 0], self.uav_xy[..., 1]].reshape(B, U, W)
        pos = C + W
        if self.config.gcla:
            out[:, :, pos : pos + 9] = (self.entropy_map[:, :C] @ self._zones)[:, None, :]
            pos += 9
        loc = self.uav_xy.reshape(B, 2 * U) * self._loc_inv
        out[:, :, pos : pos + 2 * U] = loc[:, self._loc_index]
        if self.config.agent_id:  # one-hot agent index (ours, off by default; see docs/environment.md)
            out[:, :, pos + 2 * U :] = np.eye(U, dtype=np.float32)
        return out

    def _fill_common_planes(self, out: np.ndarray, uav_planes: int) -> None:
        """Write the planes every UAV shares into ``out`` (..., planes, C): belief, entropy, known obstacles
        at 0-2, then (after ``uav_planes`` UAV planes) cells scanned, time left [, true targets]."""
        C = self.n_cells
        expand = (slice(None),) + (None,) * (out.ndim - 3)  # broadcast over a UAV axis when there is one
        out[..., 0, :] = self.belief32[:, :C][expand]
        out[..., 1, :] = self.entropy_map[:, :C][expand]
        out[..., 2, :] = self.known_obstacles[:, :C][expand]
        k = 3 + uav_planes
        out[..., k, :] = self.scanned[:, :C][expand]
        out[..., k + 1, :] = (1.0 - self.t / self.config.max_steps)[expand + (None,)]
        if self.config.privileged_state:
            out[..., k + 2, :] = (self.target_at[:, :C] >= 0)[expand]

    def shared_state(self) -> np.ndarray:
        """The global state planes every UAV shares, (n_copies, 6, N_x, N_y) float32 (``state()``).

        Planes: belief, entropy, known obstacles, UAV count per cell, cells scanned so far, fraction of time
        left; and the true targets as a 7th plane when ``privileged_state``.
        """
        B, C = self.n_copies, self.n_cells
        planes = 6 + (1 if self.config.privileged_state else 0)
        out = np.empty((B, planes, C), dtype=np.float32)
        self._fill_common_planes(out, uav_planes=1)
        counts = np.bincount((self.uav_cell + self._row_offset[:, 0] // (C + 1) * C).ravel(), minlength=B * C)
        out[:, 3] = counts.reshape(B, C)
        return out.reshape(B, planes, self.nx, self.ny)

    def agent_states(self) -> np.ndarray:
        """Agent-specific global state images, (n_copies, n_uavs, channels, N_x, N_y) float32 (SPEC §3).

        Channels: belief, entropy, known obstacles, this UAV, the other UAVs, cells scanned so far, fraction
        of time left; then the true targets when ``privileged_state``. Values lie in [0, 1].
        """
        B, U, C = self.n_copies, self.n_uavs, self.n_cells
        out = np.empty((B, U, self.config.state_channels, C), dtype=np.float32)
        self._fill_common_planes(out, uav_planes=2)
        out[:, :, 3:5] = 0.0
        rows, agents = self._rows, np.arange(U)[None, :]
        out[rows, agents, 3, self.uav_cell] = 1.0  # this UAV
        for j in range(U):  # the others: every UAV's cell, in every other UAV's image
            others = np.arange(U) != j
            out[rows, np.flatnonzero(others)[None, :], 4, self.uav_cell[:, j : j + 1]] = 1.0
        return out.reshape(B, U, -1, self.nx, self.ny)

    # ------------------------------------------------------------------ metrics and views
    def metrics(self, i: int) -> dict[str, float]:
        """The episode metrics of SPEC §4 for copy ``i`` so far."""
        return self.metrics_of(np.array([i]))[0]

    def metrics_of(self, idx: np.ndarray) -> list[dict[str, float]]:
        """:meth:`metrics` of copies ``idx``, computed together (the native VecEnv ends many episodes at once)."""
        coverage = self.scanned[idx, : self.n_cells].mean(axis=1).tolist()
        columns = [
            a[idx].tolist() for a in (self.ep_reward, self.ep_collisions, self.ep_first, self.ep_again, self.ep_false, self.t)
        ]
        out = []
        for cov, reward, coll, first, again, false, length in zip(coverage, *columns):
            out.append(
                {
                    "episode_reward": float(reward),
                    "coverage_rate": cov,
                    "collisions": coll,
                    "first_searches": first,
                    "searches_again": again,
                    "repeat_ratio": again / first if first else 0.0,
                    "false_alarms": false,
                    "length": length,
                }
            )
        return out

    def grid(self, arr: np.ndarray) -> np.ndarray:
        """A read-only (n_copies, N_x, N_y) view of a per-cell array (without the sink)."""
        view = arr[:, : self.n_cells].reshape(self.n_copies, self.nx, self.ny)
        view.flags.writeable = False
        return view


def _or_over_uavs(m: np.ndarray) -> np.ndarray:
    """The OR over axis 1 (UAVs) of a (copies, UAVs, ...) bool or integer array, as a few ``|=`` (NumPy's
    reductions over a short axis cost far more)."""
    if m.shape[1] == 1:
        return m[:, 0].copy()
    out = m[:, 0] | m[:, 1]
    for u in range(2, m.shape[1]):
        out |= m[:, u]
    return out


def _pack_bits(mask: np.ndarray, words: int) -> np.ndarray:
    """(n, K) bool -> (n, words) uint64: bit k of word k // 64 set where ``mask[:, k]``."""
    padded = np.zeros((mask.shape[0], words * 64), dtype=bool)
    padded[:, : mask.shape[1]] = mask
    return np.packbits(padded, axis=1, bitorder="little").view("<u8").astype(np.uint64)


def _readonly(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


class CopyViews:
    """Read-only views of one copy of a core, for tests and tools; a class using it sets ``core`` and
    ``copy_index``."""

    core: METSCore
    copy_index: int

    @property
    def belief_map(self) -> np.ndarray:
        """b_{x,y}: (N_x, N_y) target existence probabilities."""
        return self.core.grid(self.core.belief)[self.copy_index]

    @property
    def uav_cells(self) -> np.ndarray:
        """(n_uavs, 2) UAV cells (x, y)."""
        return _readonly(self.core.uav_xy[self.copy_index])

    @property
    def target_cells(self) -> np.ndarray:
        """(n_targets, 2) target cells (x, y)."""
        return _readonly(self.core.target_xy[self.copy_index])

    @property
    def target_states(self) -> np.ndarray:
        """(n_targets,) 0 = STATIONARY, 1 = ESCAPING."""
        return _readonly(self.core.target_state[self.copy_index])

    @property
    def targets_found(self) -> np.ndarray:
        """(n_targets,) whether each target has been first searched."""
        return _readonly(self.core.found[self.copy_index])

    @property
    def known_obstacles(self) -> np.ndarray:
        """(N_x, N_y) obstacles the UAVs have sensed."""
        return self.core.grid(self.core.known_obstacles)[self.copy_index]

    @property
    def true_obstacles(self) -> np.ndarray:
        """(N_x, N_y) all obstacles."""
        return self.core.grid(self.core.true_obstacles)[self.copy_index]

    @property
    def scanned_mask(self) -> np.ndarray:
        """(N_x, N_y) cells scanned at least once this episode."""
        return self.core.grid(self.core.scanned)[self.copy_index]

    @property
    def step_count(self) -> int:
        return int(self.core.t[self.copy_index])

    def metrics(self) -> dict[str, float]:
        """The episode metrics of SPEC §4 so far."""
        return self.core.metrics(self.copy_index)


class CopyView(CopyViews):
    """The views of copy ``i`` of ``core`` (what the native VecEnv's ``get_attr`` reads per slot)."""

    def __init__(self, core: METSCore, i: int) -> None:
        self.core, self.copy_index = core, i

    @property
    def config(self) -> METSConfig:
        return self.core.config
