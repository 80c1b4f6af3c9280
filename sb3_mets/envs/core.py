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
        self.entropy_map = np.zeros((B, C + 1))
        # what the LSFV shows per cell (float32): H(b), or -1 for known obstacles and the sink (off the map)
        self.lsfv_values = np.full((B, C + 1), -1.0, dtype=np.float32)
        # cells whose LSFV window holds an obstacle not yet known: only a UAV on one of them can discover one
        self.sees_unknown = np.zeros((B, C + 1), dtype=bool)
        self.obstacle_cells = np.full((B, cfg.n_obstacles), C, dtype=np.int64)  # padded with the sink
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
        self.rngs = [np.random.default_rng() for _ in range(B)]
        self._make_views()

    def _make_views(self) -> None:
        """Flat views (``*_flat``) of the per-cell arrays (see step()); rebuilt after unpickling, which would
        split them from their arrays."""
        self._belief_flat = self.belief.reshape(-1)
        self._lsfv_flat = self.lsfv_values.reshape(-1)
        self._sees_flat = self.sees_unknown.reshape(-1)
        self._above_flat = self.above.reshape(-1)
        self._target_at_flat = self.target_at.reshape(-1)
        self._entropy_flat = self.entropy_map.reshape(-1)
        self._known_flat = self.known_obstacles.reshape(-1)
        self._collide_flat = self.collide.reshape(-1)
        self._scanned_flat = self.scanned.reshape(-1)
        self._scanned_now_flat = self.scanned_now.reshape(-1)
        self._report_flat = self.report_prob.reshape(-1)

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
        layout = np.stack([self.rngs[i].choice(self._placeable, size=n_obs + T, replace=False) for i in idx])
        self._set_obstacles(idx, layout[:, :n_obs])
        tgt_cells = layout[:, n_obs:]
        self.target_cell[idx] = tgt_cells
        self.target_xy[idx] = self._cell_xy[tgt_cells]
        self.target_at[idx] = -1
        self.target_at[idx[:, None], tgt_cells] = np.arange(T)[None, :]
        self.belief[idx] = cfg.prior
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
        cfg, B, C = self.config, self.n_copies, self.n_cells
        draws = np.empty((B, self._n_draws))
        for i, g in enumerate(self.rngs):
            g.random(out=draws[i])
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
        # obstacles within a UAV's LSFV window become known to all (only UAVs that see one do any work)
        sees = self._sees_flat[cell + off[:, 0]]
        if sees.any():
            self._discover_obstacles(sees)
        flat = cells.reshape(-1)
        h = entropy(bflat[flat])
        self._entropy_flat[flat] = h
        self._lsfv_flat[flat] = np.where(self._known_flat[flat], -1.0, h)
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
        self.entropy_map[:] = entropy(self.belief)
        self.total_entropy = self.entropy_map[:, :C].sum(axis=1)
        self.lsfv_values[:] = np.where(self.known_obstacles, -1.0, self.entropy_map)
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
        risen = np.unique(risen)
        risen = risen[(self._target_at_flat[risen] < 0) & (risen % (C + 1) != C)]
        return np.bincount(risen // (C + 1), minlength=self.n_copies)

    def _update_obstacle_views(self, idx: np.ndarray) -> None:
        """The LSFV values of copies ``idx`` (H(b), or -1 for known obstacles and the sink), and where an
        unknown obstacle can be seen from (obstacle and window are symmetric: a cell sees an obstacle iff
        the obstacle's window holds the cell)."""
        self.lsfv_values[idx] = np.where(self.known_obstacles[idx], -1.0, self.entropy_map[idx])
        self._refresh_sees_unknown(idx)

    def _refresh_sees_unknown(self, idx: np.ndarray) -> None:
        C = self.n_cells
        cells = self.obstacle_cells[idx]
        unknown = ~self.known_obstacles[idx[:, None], cells]  # the sink padding is "known"
        self.sees_unknown[idx] = False
        rows = np.broadcast_to(idx[:, None], cells.shape)[unknown]
        self.sees_unknown[rows[:, None], self._win_table_ext[cells[unknown]]] = True
        self.sees_unknown[idx, C] = False

    def _discover_obstacles(self, sees: np.ndarray) -> None:
        """Obstacles within the LSFV window of a UAV standing where ``sees`` (n_copies, n_uavs) says one can
        be seen become known to all (SPEC §2 phase 3)."""
        b, u = np.nonzero(sees)
        cells = self.obstacle_cells[b]  # (k, K)
        d = np.abs(self._cell_xy_ext[cells] - self.uav_xy[b, u][:, None, :]).max(axis=-1)
        new = (d <= self.config.obstacle_radius) & ~self.known_obstacles[b[:, None], cells]
        if not new.any():
            return
        rows = np.broadcast_to(b[:, None], cells.shape)[new]
        self.known_obstacles[rows, cells[new]] = True
        self.lsfv_values[rows, cells[new]] = -1.0
        self._refresh_sees_unknown(np.unique(rows))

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
        near_uav = np.zeros(self.n_copies * (self.n_cells + 1), dtype=bool)  # cells within n_t of a UAV
        near_uav[self._alert_table[self.uav_cell] + self._row_offset] = True
        alerted = near_uav[self.target_cell + self._row_offset[:, 0]]
        start = alerted & (self.target_state == STATIONARY) & (self.attempts_left > 0)
        if start.any():
            self.target_state[start] = ESCAPING
            self.escape_left[start] = cfg.escape_cells
            self.attempts_left[start] -= 1
            self.escape_moving[start] = draws[:, :T][start] < cfg.escape_move_prob
            direction = np.minimum((draws[:, T:] * 8).astype(np.intp), 7)
            self.escape_dir[start] = ESCAPE_DELTAS[direction[start]]
        esc = self.target_state == ESCAPING
        if not esc.any():
            return
        old_cells = self.target_cell.copy()
        movers = esc & self.escape_moving & (self.escape_left > 0)
        if movers.any():
            self._move_targets(movers)
        self.escape_left[esc] = np.maximum(self.escape_left[esc] - 1, 0)
        self.target_state[esc & (self.escape_left == 0)] = STATIONARY
        # the report probabilities follow the targets (old cells first: a target may move into one)
        self.report_prob[self._rows, old_cells] = 1.0 - cfg.sensor_p
        self.report_prob[self._rows, self.target_cell] = np.where(
            self.target_state == ESCAPING, cfg.escape_detect_prob, cfg.sensor_p
        )

    def _move_targets(self, movers: np.ndarray) -> None:
        """Move the ``movers`` (n_copies, n_targets) one cell along their escape direction, one target at a
        time in index order: a move into the border, an obstacle or another target ends that escape.

        The order matters only where movers interact (one moving into a cell another leaves or enters).
        Those few are moved one at a time; every other mover is moved in one batched step, which gives
        the same result since no other target enters its old or new cell this step.
        """
        C = self.n_cells
        rows = self._rows
        new = self.target_xy + self.escape_dir  # (B, T, 2)
        inside = (new[..., 0] >= 0) & (new[..., 0] < self.nx) & (new[..., 1] >= 0) & (new[..., 1] < self.ny)
        ncell = np.where(inside, new[..., 0] * self.ny + new[..., 1], C)
        occupant = self.target_at[rows, ncell]  # the target now standing there (-1: none; the sink has none)
        occupant_moves = (occupant >= 0) & np.take_along_axis(movers, np.maximum(occupant, 0), axis=1)
        # blocked whatever the order: off the map, an obstacle, or a target that does not move this step
        blocked = movers & (~inside | self.true_obstacles[rows, ncell] | ((occupant >= 0) & ~occupant_moves))
        free = movers & ~blocked
        others = ~np.eye(self.n_targets, dtype=bool)[None]
        pair = free[:, :, None] & free[:, None, :] & others  # (B, j, k): two free movers
        same_new = ((ncell[:, :, None] == ncell[:, None, :]) & pair).any(axis=2)
        targeted = ((self.target_cell[:, :, None] == ncell[:, None, :]) & pair).any(axis=2)  # j's cell is k's goal
        ordered = free & (occupant_moves | same_new | targeted)
        simple = free & ~ordered
        self.escape_left[blocked] = 0  # a blocked move ends the escape early
        if simple.any():
            b, j = np.nonzero(simple)
            self._apply_moves(b, j, new[b, j], ncell[b, j])
        for j in np.flatnonzero(ordered.any(axis=0)):  # the interacting few, in target order
            b = np.flatnonzero(ordered[:, j])
            stop = self.target_at[b, ncell[b, j]] >= 0
            self.escape_left[b[stop], j] = 0
            go = b[~stop]
            if go.size:
                self._apply_moves(go, np.full(go.size, j), new[go, j], ncell[go, j])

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
        out[:, :, :C] = self.belief[:, None, :C]
        win = self._win_table[self.uav_cell] + self._row_offset  # (B, U, W) flat cells of each LSFV
        out[:, :, C : C + W] = self._lsfv_flat[win]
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
        out[..., 0, :] = self.belief[:, :C][expand]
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
        first = int(self.ep_first[i])
        return {
            "episode_reward": float(self.ep_reward[i]),
            "coverage_rate": float(self.scanned[i, : self.n_cells].mean()),
            "collisions": int(self.ep_collisions[i]),
            "first_searches": first,
            "searches_again": int(self.ep_again[i]),
            "repeat_ratio": float(self.ep_again[i] / first) if first else 0.0,
            "false_alarms": int(self.ep_false[i]),
            "length": int(self.t[i]),
        }

    def grid(self, arr: np.ndarray) -> np.ndarray:
        """A read-only (n_copies, N_x, N_y) view of a per-cell array (without the sink)."""
        view = arr[:, : self.n_cells].reshape(self.n_copies, self.nx, self.ny)
        view.flags.writeable = False
        return view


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
