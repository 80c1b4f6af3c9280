"""The target existence probability map (TEPM) of every copy, with what the observations read from it."""

from __future__ import annotations

import numpy as np

from sb3_mets.envs.belief import bayes_update, entropy
from sb3_mets.envs.geometry import GridGeometry

__all__ = ["TEPM"]


class TEPM:
    """b_{x,y} of ``n_copies`` copies, (n_copies, cells + 1) (the last column is the sink, never read).

    It owns what is derived from b and keeps it in step in one place, :meth:`_refresh`: ``belief32`` (b as
    the observations carry it, float32), ``entropy`` (H(b), Eq. 8) and the LSFV map (H(b), or −1 for known
    obstacles and off the map). The LSFV map is padded by the window's half-width with −1, so that each
    UAV's window is a slice of it (:meth:`windows`). Beliefs change through :meth:`scan` (Eq. 2) and
    :meth:`relax` (Eq. 15); obstacles become −1 through :meth:`mark_obstacles`. It also keeps the record of the
    scans (which cells the last scan covered, :meth:`scanned_this_step`, and which this episode, :attr:`scanned`)
    and of b > ε (:meth:`risen_above_threshold`), which the step's events read (phase 4).

    The obstacles the UAVs know are the obstacle maps' (``ObstacleMaps.known``, (n_copies, cells + 1)): the
    methods that write the LSFV take them as ``known``.
    """

    def __init__(self, config, geometry: GridGeometry, n_copies: int) -> None:
        self.config, self.geometry = config, geometry
        self.n_copies = B = n_copies
        C = geometry.n_cells
        self.belief = np.full((B, C + 1), config.prior)
        self.belief32 = self.belief.astype(np.float32)
        self.entropy = np.zeros((B, C + 1))
        #: b > ε, as of the last event check (docs/environment.md, "One step", phase 4: :meth:`risen_above_threshold`)
        self.above = np.zeros((B, C + 1), dtype=bool)
        # the step (counted from the map's making) at which each cell was last scanned, and the step at which
        # each copy's episode began: "scanned this step" (phase 4) and "scanned this episode" (coverage) both
        # read from them
        self._last_scan = np.zeros((B, C + 1), dtype=np.int64)
        self._scan_stamp = 0
        self._episode_stamp = np.zeros(B, dtype=np.int64)
        p = self._pad = max(config.obstacle_radius, 1)
        nx, ny = config.grid_size
        self.lsfv_padded = np.full((B, nx + 2 * p, ny + 2 * p), -1.0, dtype=np.float32)
        self._pad_stride = (nx + 2 * p) * (ny + 2 * p)
        xs, ys = np.divmod(np.arange(C), ny)
        self._pad_of = np.append((xs + p) * (ny + 2 * p) + ys + p, 0).astype(np.intp)  # cell -> padded; sink -> a border
        self._pad_row = np.arange(B) * self._pad_stride
        self._scan_pad = self._pad_of[geometry.scan_disc]  # (cells, disc): the scan discs, in padded indices
        self._row_start = geometry.row_starts(B)
        sensor_p = config.sensor_p
        self._degenerate = not 1e-9 < sensor_p < 1 - 1e-9  # the likelihood ratio of Eq. 2 over/underflows there
        self._lr = (1.0, 1.0) if self._degenerate else ((1 - sensor_p) / sensor_p, sensor_p / (1 - sensor_p))
        self._clip = config.belief_clip
        self._make_views()

    def _make_views(self) -> None:
        """Flat views (rebuilt after unpickling, which would split them from their arrays): 1-D fancy indexing
        costs much less than 2-D, and the scans run every step."""
        self.flat = self.belief.reshape(-1)
        self.above_flat = self.above.reshape(-1)
        self._last_scan_flat = self._last_scan.reshape(-1)
        self._belief32_flat = self.belief32.reshape(-1)
        self._entropy_flat = self.entropy.reshape(-1)
        self._lsfv_flat = self.lsfv_padded.reshape(-1)
        p, r, (nx, ny) = self._pad, self.config.obstacle_radius, self.config.grid_size
        self._lsfv_interior = self.lsfv_padded[:, p : p + nx, p : p + ny]
        # every (2r+1)² window of the padded map, by its centre cell: windows[b, x, y] is the LSFV at (x, y)
        self._windows = np.lib.stride_tricks.sliding_window_view(self.lsfv_padded, (2 * r + 1,) * 2, axis=(1, 2))[
            :, p - r :, p - r :
        ]

    def __getstate__(self) -> dict:
        views = (
            "flat",
            "above_flat",
            "_last_scan_flat",
            "_belief32_flat",
            "_entropy_flat",
            "_lsfv_flat",
            "_lsfv_interior",
            "_windows",
        )
        return {k: v for k, v in self.__dict__.items() if k not in views}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._make_views()

    # ------------------------------------------------------------------ changes of b
    def reset(self, idx: np.ndarray, known: np.ndarray) -> None:
        """b = prior in copies ``idx``, and everything derived from it."""
        self.belief[idx] = self.config.prior
        self.belief32[idx] = self.config.prior
        self.entropy[idx] = float(entropy(np.float64(self.config.prior)))
        self.above[idx] = self.config.prior > self.config.confirm_threshold
        self._episode_stamp[idx] = self._scan_stamp
        self.redraw_lsfv(idx, known)

    def redraw_lsfv(self, idx: np.ndarray, known: np.ndarray) -> None:
        """The whole LSFV map of copies ``idx``, from H(b) and the known obstacles."""
        C = self.geometry.n_cells
        if len(idx) == self.n_copies and (idx == np.arange(self.n_copies)).all():
            idx = slice(None)  # every copy (a reset of the native VecEnv): slices, not fancy indexing
        values = np.where(known[idx, :C], -1.0, self.entropy[idx, :C])
        self._lsfv_interior[idx] = values.reshape(-1, *self.config.grid_size)

    def scan(self, uav_cell: np.ndarray, draws: np.ndarray, report_prob: np.ndarray, known: np.ndarray) -> np.ndarray:
        """Phase 3 of docs/environment.md, "One step": every UAV at ``uav_cell`` (n_copies, n_uavs) scans each
        cell of its disc once. The report z is "target" where the cell's ``report_prob`` (n_copies, cells + 1)
        exceeds its uniform draw (``draws``, (n_copies, n_uavs · disc), UAV-major). Eq. 2 updates b UAV by UAV,
        so that two UAVs over one cell give two updates: p_s = p for a "target" report and 1 − p for "no
        target"; then b is clipped to ``belief_clip``. Returns the flat cells scanned, (n_copies · n_uavs · disc,)."""
        cells = self.geometry.scan_disc[uav_cell] + self._row_start[:, :, None]  # (B, U, D) flat
        z = draws.reshape(cells.shape) < report_prob.reshape(-1)[cells]
        lo, hi = self._clip
        b = self.flat
        if self._degenerate:
            for u in range(cells.shape[1]):
                b[cells[:, u]] = bayes_update(b[cells[:, u]], z[:, u], self.config.sensor_p, self._clip)
        else:  # Eq. 2 as a likelihood ratio: b' = b / (b + LR (1 - b)), LR = (1 - p_s) / p_s
            lr = np.where(z, self._lr[0], self._lr[1])
            for u in range(cells.shape[1]):
                idx = cells[:, u]
                prior = b[idx]
                post = 1.0 - prior
                post *= lr[:, u]
                post += prior
                np.divide(prior, post, out=post)
                b[idx] = np.minimum(np.maximum(post, lo, out=post), hi, out=post)
        flat = cells.reshape(-1)
        self._refresh(flat, known, (self._scan_pad[uav_cell] + self._pad_row[:, None, None]).reshape(-1))
        self._scan_stamp += 1
        self._last_scan_flat[flat] = self._scan_stamp
        return flat

    def relax(self, rows: np.ndarray, area: np.ndarray, factor: np.ndarray, known: np.ndarray) -> np.ndarray:
        """Eq. 15 as docs/environment.md, "Readings of the paper" reads it, on the cells ``area`` (k, A) of
        copies ``rows`` (k,): b ← p_max + (b − p_max) · ``factor`` (k,), then clipped; a factor in [0, 1] keeps b between its
        value and p_max. Returns the flat cells changed."""
        flat = (area + (rows * (self.geometry.n_cells + 1))[:, None]).reshape(-1)
        p_max, (lo, hi) = self.config.p_max, self._clip
        post = p_max + (self.flat[flat] - p_max) * np.repeat(factor, area.shape[1])
        self.flat[flat] = np.clip(post, lo, hi)
        self._refresh(flat, known)
        return flat

    def mark_obstacles(self, rows: np.ndarray, cells: np.ndarray) -> None:
        """The LSFV shows −1 on newly known obstacle ``cells`` of copies ``rows``."""
        self._lsfv_flat[self._pad_row[rows] + self._pad_of[cells]] = -1.0

    def _refresh(self, flat: np.ndarray, known: np.ndarray, padded: np.ndarray | None = None) -> None:
        """belief32, H(b) and the LSFV at the flat cells whose b changed (the one place they are written);
        ``padded``: the same cells' indices in the padded LSFV map, where the caller has them."""
        b = self.flat[flat]
        self._belief32_flat[flat] = b
        h = entropy(b)
        self._entropy_flat[flat] = h
        if padded is None:
            rows, cells = np.divmod(flat, self.geometry.n_cells + 1)
            padded = self._pad_row[rows] + self._pad_of[cells]
        self._lsfv_flat[padded] = np.where(known.reshape(-1)[flat], -1.0, h)

    # ------------------------------------------------------------------ reads
    @property
    def scanned(self) -> np.ndarray:
        """(n_copies, cells + 1) bool: scanned at least once this episode."""
        return self._last_scan > self._episode_stamp[:, None]

    def scanned_this_step(self, flat: np.ndarray) -> np.ndarray:
        """Whether each of the flat cells ``flat`` was scanned by the last :meth:`scan`."""
        return self._last_scan_flat[flat] == self._scan_stamp

    def risen_above_threshold(self, flat: np.ndarray) -> np.ndarray:
        """The flat cells among ``flat`` whose b is above ε (``confirm_threshold``) now and was not at the last
        check; ``above`` is brought up to date. A cell listed twice has one belief: it is written the same twice."""
        now = self.flat[flat] > self.config.confirm_threshold
        risen = flat[now & ~self.above_flat[flat]]
        self.above_flat[flat] = now
        return risen

    def total_entropy(self) -> np.ndarray:
        """Σ_cells H(b) per copy (Eq. 13's sums), in bits."""
        return self.entropy[:, : self.geometry.n_cells].sum(axis=1)

    def windows(self, uav_xy: np.ndarray) -> np.ndarray:
        """The LSFV window of every UAV, (n_copies, n_uavs, (2 n_o + 1)²), one strided copy."""
        B, U = uav_xy.shape[:2]
        return self._windows[np.arange(B)[:, None], uav_xy[..., 0], uav_xy[..., 1]].reshape(B, U, -1)
