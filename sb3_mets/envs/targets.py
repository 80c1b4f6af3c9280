"""The escape targets of every copy: where they stand, their escapes (docs/environment.md, "One step", phase 5),
what a scan of their cells reports (phase 3), and their searches (phase 4)."""

from __future__ import annotations

import numpy as np

from sb3_mets.envs.geometry import ESCAPE_DELTAS, GridGeometry

__all__ = ["EscapeTargets", "STATIONARY", "ESCAPING"]

STATIONARY, ESCAPING = 0, 1


class EscapeTargets:
    """``n_targets`` targets in each of ``n_copies`` copies; arrays are (n_copies, n_targets) unless said.

    Position: ``cell`` (flat), ``xy``, and ``at`` (n_copies, cells + 1): which target stands on a cell (−1:
    none). Escape: ``state`` (STATIONARY / ESCAPING), ``escape_left`` (steps of the period left),
    ``attempts_left``, ``moving`` (it flees rather than stays put), ``direction``. Searches: ``found`` (first
    searched), ``first_search_step``/``first_search_cell``, ``last_search_cell``, ``awaiting_research`` (an
    escape moved it off its last searched cell and it has not been searched again since) and ``can_arm`` (its
    present escape has not yet armed a search again: one per escape). :meth:`record_searches` and :meth:`react`
    return the step's searches and escapes; the episode's counts are the core's (``EpisodeTally``).
    ``report_prob`` (n_copies, cells + 1): P(a scan reports "target") per cell.
    """

    def __init__(self, config, geometry: GridGeometry, n_copies: int) -> None:
        self.config, self.geometry = config, geometry
        self.n_copies, self.n_targets = B, T = n_copies, config.n_targets
        stride = geometry.n_cells + 1
        self.cell = np.zeros((B, T), dtype=np.int64)
        self.xy = np.zeros((B, T, 2), dtype=np.int64)
        self.at = np.full((B, stride), -1, dtype=np.int64)
        self.state = np.zeros((B, T), dtype=np.int64)
        self.escape_left = np.zeros((B, T), dtype=np.int64)
        self.attempts_left = np.zeros((B, T), dtype=np.int64)
        self.moving = np.zeros((B, T), dtype=bool)
        self.direction = np.zeros((B, T, 2), dtype=np.int64)
        self.found = np.zeros((B, T), dtype=bool)
        self.first_search_step = np.zeros((B, T), dtype=np.int64)
        self.first_search_cell = np.zeros((B, T), dtype=np.int64)
        self.last_search_cell = np.full((B, T), -1, dtype=np.int64)
        self.awaiting_research = np.zeros((B, T), dtype=bool)
        self.can_arm = np.zeros((B, T), dtype=bool)
        self._moved = np.zeros((B, T), dtype=bool)  # has moved in its present escape
        # the payload (docs/environment.md, "One step", phase 3): truthful scans, or with sensor_noise right
        # with probability p; over an escaping target a report of "target" with escape_detect_prob (its false
        # information)
        p = config.sensor_p
        self._report = (1.0 - p, p) if config.sensor_noise else (0.0, 1.0)  # (empty cell, stationary target)
        self.report_prob = np.full((B, stride), self._report[0])
        self._row_start = geometry.row_starts(B)
        self._goal_count = np.zeros(B * stride, dtype=np.int32)  # scratch of _move, kept at zero
        self._near = np.zeros(B * stride, dtype=bool)  # scratch of react, kept False
        self._make_views()

    def _make_views(self) -> None:
        self._at_flat = self.at.reshape(-1)
        self._report_flat = self.report_prob.reshape(-1)

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if not k.endswith("_flat")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._make_views()

    # ------------------------------------------------------------------ placing
    def place(self, idx: np.ndarray, cells: np.ndarray) -> None:
        """Targets on ``cells`` (k, n_targets) of copies ``idx``: STATIONARY, every escape attempt left, unfound."""
        T = self.n_targets
        self.cell[idx] = cells
        self.xy[idx] = self.geometry.cell_xy[cells]
        self.at[idx] = -1
        self.at[idx[:, None], cells] = np.arange(T)[None, :]
        self.state[idx] = STATIONARY
        self.escape_left[idx] = 0
        self.attempts_left[idx] = self.config.escape_attempts
        self.moving[idx] = False
        self.direction[idx] = 0
        self.found[idx] = False
        self.first_search_step[idx] = 0
        self.first_search_cell[idx] = 0
        self.last_search_cell[idx] = -1
        self.awaiting_research[idx] = False
        self.can_arm[idx] = False
        self._moved[idx] = False
        self.refresh_reports(idx)

    # ------------------------------------------------------------------ searches (docs/environment.md, "One step", phase 4)
    def record_searches(self, seen: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Targets ``seen`` (scanned this step with b > ε at their cell) are first searched, or searched again
        when an escape has moved them off their last searched cell since. Returns per copy (first, again, first
        searches of targets that had not yet started an escape)."""
        first = seen & ~self.found
        again = seen & self.found & self.awaiting_research
        self.searched_now = (first, again)  # this step's searches per target, which the reward's split reads
        before = (first & (self.attempts_left == self.config.escape_attempts)).sum(axis=1)
        self.found |= first
        self.first_search_step[first] = np.broadcast_to(t[:, None], first.shape)[first]
        self.first_search_cell[first] = self.cell[first]
        hit = first | again
        self.last_search_cell[hit] = self.cell[hit]
        self.awaiting_research &= ~hit
        return first.sum(axis=1), again.sum(axis=1), before

    # ------------------------------------------------------------------ escapes (docs/environment.md, "One step", phase 5)
    def react(
        self, near_uav_cells: np.ndarray, flee_draws: np.ndarray, direction_draws: np.ndarray, obstacles: np.ndarray
    ) -> np.ndarray:
        """Alerted stationary targets start an escape; escaping targets move on. Returns per copy the escapes whose
        target made its first move this step.

        :param near_uav_cells: (n_copies, n_uavs, A) flat cells within ``target_alert_radius`` of each UAV
        :param flee_draws: (n_copies, n_targets) uniforms: a starting target flees when below P_c
        :param direction_draws: (n_copies, n_targets) uniforms: its direction, one of the 8 moves
        :param obstacles: the true obstacles (n_copies, cells + 1; ``ObstacleMaps.true``), which end an escape
        """
        cfg = self.config
        near = self._near  # cells within n_t of a UAV, set for this look-up and cleared after it
        around = (near_uav_cells + self._row_start[:, :, None]).reshape(-1)
        near[around] = True
        alerted = near[self.cell + self._row_start]
        near[around] = False
        start = alerted & (self.state == STATIONARY) & (self.attempts_left > 0)
        if start.any():
            sb, sj = np.nonzero(start)
            self.state[sb, sj] = ESCAPING
            self.escape_left[sb, sj] = cfg.escape_cells
            self.attempts_left[sb, sj] -= 1
            self.moving[sb, sj] = flee_draws[sb, sj] < cfg.escape_move_prob
            self.direction[sb, sj] = ESCAPE_DELTAS[np.minimum((direction_draws[sb, sj] * 8).astype(np.intp), 7)]
            self.can_arm[sb, sj] = True
            self._moved[sb, sj] = False
        escapes = np.zeros(self.n_copies, dtype=np.int64)
        escaping = self.state == ESCAPING
        if not escaping.any():
            return escapes
        old_cells = self.cell.copy()
        movers = escaping & self.moving & (self.escape_left > 0)
        if movers.any():
            self._move(movers, escapes, obstacles.reshape(-1))
        self.escape_left -= escaping & (self.escape_left > 0)
        self.state[escaping & (self.escape_left == 0)] = STATIONARY
        # what a scan reports follows the targets (old cells first: a target may move into one)
        self._report_flat[old_cells + self._row_start] = self._report[0]
        self._report_flat[self.cell + self._row_start] = np.where(
            self.state == ESCAPING, cfg.escape_detect_prob, self._report[1]
        )
        return escapes

    def refresh_reports(self, idx: np.ndarray) -> None:
        """``report_prob`` of copies ``idx`` from the targets' cells and states (after a hand-made change)."""
        self.report_prob[idx] = self._report[0]
        rows = idx[:, None]
        self.report_prob[rows, self.cell[idx]] = np.where(
            self.state[idx] == ESCAPING, self.config.escape_detect_prob, self._report[1]
        )

    def _move(self, movers: np.ndarray, escapes: np.ndarray, obstacles_flat: np.ndarray) -> None:
        """Move the ``movers`` one cell along their escape direction, one target at a time in index order: a
        move into the border, an obstacle or another target ends that escape. ``escapes`` (per copy) counts the
        escapes whose target moves for the first time.

        The order matters only where movers interact (one moving into a cell another leaves or enters).
        Those few are moved one at a time; every other mover is moved in one batched step, which gives the
        same result since no other target enters its old or new cell this step.
        """
        g = self.geometry
        stride = g.n_cells + 1
        mb, mj = np.nonzero(movers)
        new = self.xy[mb, mj] + self.direction[mb, mj]  # (k, 2)
        nx_, ny_ = new[:, 0], new[:, 1]
        inside = (nx_ >= 0) & (nx_ < g.nx) & (ny_ >= 0) & (ny_ < g.ny)
        goal = mb * stride + np.where(inside, nx_ * g.ny + ny_, g.sink)  # flat cell (the sink: off the map)
        occupant = self._at_flat[goal]  # the target now standing there (-1: none; the sink has none)
        occupied = occupant >= 0
        occupant_moves = occupied & movers[mb, np.maximum(occupant, 0)]
        # blocked whatever the order: off the map, an obstacle, or a target that does not move this step
        blocked = ~inside | obstacles_flat[goal] | (occupied & ~occupant_moves)
        self.escape_left[mb[blocked], mj[blocked]] = 0
        free = ~blocked
        # a free mover interacts when another free mover has the same goal, or has its cell as goal (counted
        # per flat cell: a pairwise comparison costs more)
        fgoal = goal[free]
        count = self._goal_count
        np.add.at(count, fgoal, 1)
        own = mb[free] * stride + self.cell[mb[free], mj[free]]
        interacts = (count[fgoal] > 1) | (count[own] > 0) | occupant_moves[free]
        count[fgoal] = 0
        fb, fj, fnew = mb[free], mj[free], new[free]
        simple = ~interacts
        if simple.any():
            self._apply_moves(fb[simple], fj[simple], fnew[simple], fgoal[simple] - fb[simple] * stride, escapes)
        if interacts.any():  # the interacting few, in target order
            ib, ij, inew, igoal = fb[interacts], fj[interacts], fnew[interacts], fgoal[interacts]
            for j in np.unique(ij):
                sel = ij == j
                b, cells = ib[sel], igoal[sel] - ib[sel] * stride
                stop = self.at[b, cells] >= 0
                self.escape_left[b[stop], j] = 0
                go = ~stop
                if go.any():
                    self._apply_moves(b[go], np.full(int(go.sum()), j), inew[sel][go], cells[go], escapes)

    def _apply_moves(self, b: np.ndarray, j: np.ndarray, xy: np.ndarray, cells: np.ndarray, escapes: np.ndarray) -> None:
        self.at[b, self.cell[b, j]] = -1
        self.xy[b, j] = xy
        self.cell[b, j] = cells
        self.at[b, cells] = j
        first_move = ~self._moved[b, j]
        self._moved[b, j] = True
        np.add.at(escapes, b[first_move], 1)
        # an escape that moves a searched target off its last searched cell arms one search again
        arm = self.found[b, j] & self.can_arm[b, j] & (cells != self.last_search_cell[b, j])
        self.awaiting_research[b[arm], j[arm]] = True
        self.can_arm[b[arm], j[arm]] = False
