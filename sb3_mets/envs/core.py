"""The METS simulation core (docs/environment.md, "The scenario" to "Reward and metrics"), batched over a leading
axis of env copies.

One :class:`METSCore` holds ``n_copies`` independent scenarios in arrays shaped ``(n_copies, ...)`` and
steps them all at once; :meth:`METSCore.step` runs the six phases of docs/environment.md, "One step", one
method each. Its
parts own their arrays: :class:`~sb3_mets.envs.tepm.TEPM` the belief map and what the observations read
from it, :class:`~sb3_mets.envs.obstacles.ObstacleMaps` the obstacles (true, known, collision),
:class:`~sb3_mets.envs.targets.EscapeTargets` the targets, their escapes and searches,
:class:`~sb3_mets.envs.draws.StepDraws` each copy's seeded stream, and
:class:`~sb3_mets.envs.geometry.GridGeometry` the grid's look-up tables. The observation and state
layouts come from :mod:`sb3_mets.envs.layout`.

The PettingZoo env is a view of a one-copy core; the native VecEnv exposes a many-copy core. This module
knows nothing of PettingZoo, Gymnasium or SB3.
"""

from __future__ import annotations

import numpy as np

from sb3_mets.envs.config import METSConfig
from sb3_mets.envs.draws import StepDraws
from sb3_mets.envs.ego import EgoLayout, ego_observations, map_table, team_map
from sb3_mets.envs.geometry import ACTION_DELTAS, ACTION_NAMES, ESCAPE_DELTAS, GridGeometry, zone_matrix
from sb3_mets.envs.layout import ObservationLayout, StateLayout
from sb3_mets.envs.obstacles import ObstacleMaps
from sb3_mets.envs.sightings import FollowedMaps
from sb3_mets.envs.tally import EpisodeTally
from sb3_mets.envs.targets import ESCAPING, STATIONARY, EscapeTargets
from sb3_mets.envs.team_plan import TeamPlan, plan_in_turns, plan_values
from sb3_mets.envs.tepm import TEPM

__all__ = [
    "METSCore",
    "CopyViews",
    "CopyView",
    "ACTION_DELTAS",
    "ACTION_NAMES",
    "ESCAPE_DELTAS",
    "STATIONARY",
    "ESCAPING",
    "METRIC_KEYS",
    "check_actions",
    "zone_matrix",
]

#: the episode metrics (docs/environment.md, "Reward and metrics"), in the order they are reported
METRIC_KEYS = (
    "episode_reward",
    "coverage_rate",
    "collisions",
    "first_searches",
    "searches_again",
    "repeat_ratio",
    "escapes",
    "first_before_escape",
    "false_alarms",
    "length",
)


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
    """``n_copies`` METS scenarios stepped together (docs/environment.md, "The scenario" to "Reward and metrics").

    Each copy draws, at every step, ``n_uavs × disc`` scan values (UAV-major, disc order), then ``n_targets``
    flee values and ``n_targets`` direction values, whatever happens in it (:class:`StepDraws`).

    :param config: the scenario
    :param n_copies: number of independent copies (the leading axis of every array)
    """

    def __init__(self, config: METSConfig, n_copies: int = 1) -> None:
        if not isinstance(n_copies, (int, np.integer)) or n_copies < 1:
            raise ValueError(f"n_copies={n_copies!r} is invalid; allowed: an integer >= 1.")
        self.config = cfg = config
        self.n_copies = B = int(n_copies)
        self.geometry = g = GridGeometry(cfg)
        self.nx, self.ny, self.n_cells = g.nx, g.ny, g.n_cells
        self.n_uavs, self.n_targets = U, T = cfg.n_uavs, cfg.n_targets
        self.disc_size = g.scan_disc.shape[1]
        self.window_size = g.lsfv_window.shape[1]
        self.obs_layout = ObservationLayout.of(cfg)
        self.state_layout = StateLayout.of(cfg)
        self.team_layout = StateLayout.of(cfg, team=True)
        self.ego_layout = EgoLayout.of(cfg)

        self.obstacles = ObstacleMaps(g, B, cfg.n_obstacles)
        self.tepm = TEPM(cfg, g, B)
        self.targets = EscapeTargets(cfg, g, B)
        self.draws = StepDraws(B, U * self.disc_size + 2 * T, cfg.max_steps)
        self.uav_cell = np.zeros((B, U), dtype=np.int64)
        self.uav_xy = np.zeros((B, U, 2), dtype=np.int64)
        self.t = np.zeros(B, dtype=np.int64)
        self.total_entropy = np.zeros(B)  # Σ H(b) at the end of the last step
        self.tally = EpisodeTally(B)  # the episode metrics' counters
        # the last step's events, per copy (infos and tests)
        self.step_first = np.zeros(B, dtype=np.int64)
        self.step_again = np.zeros(B, dtype=np.int64)
        self.step_false = np.zeros(B, dtype=np.int64)
        self.step_collisions = np.zeros((B, U), dtype=bool)
        self.step_info_gain = np.zeros(B)
        self._own_split = cfg.reward_split == "own"
        self._team_share = float(cfg.team_share)
        #: with the escape cue or the plan's bonuses, the sightings and the escape cue followed from step to step
        #: (docs/environment.md, "The team's plan", "The escape cue"), as the greedy planner follows them
        follows = FollowedMaps.needed(cfg)
        self.followed = FollowedMaps(cfg, g, B, self.tepm.belief32[:, : g.n_cells]) if follows else None
        #: the followed escape cue (None without it) and sightings (None without their bonus)
        self.escape_cue = self.followed.cue if follows else None
        self.sightings = self.followed.sightings if cfg.plan_sighting_bonus else None
        self.uav_reward = np.zeros((B, U))  # the UAVs' shares of the last step's reward, with reward_split "own"

        self._row_start = g.row_starts(B)
        self._zeros = np.zeros(B, dtype=np.int64)
        w1, w2, w3 = cfg.reward_weights
        self._reward_coef = (w1 * cfg.r_first, w1 * cfg.r_again, w2, w3 * cfg.r_collision)
        # the observation's own and other cells: columns of the (B, 2U) array of UAV cells, scaled to [0, 1]
        self._loc_scale = 1.0 / np.array([max(g.nx - 1, 1), max(g.ny - 1, 1)] * U, dtype=np.float64)
        self._loc_columns = np.array(
            [[2 * i, 2 * i + 1] + [c for j in range(U) if j != i for c in (2 * j, 2 * j + 1)] for i in range(U)],
            dtype=np.intp,
        )
        sl = self.obs_layout.slices()
        self._obs_slices = sl
        self._loc_slice = slice(sl["own_cell"].start, sl["other_cells"].stop)

    @property
    def scanned(self) -> np.ndarray:
        """(n_copies, cells + 1) bool: scanned at least once this episode (the TEPM's record)."""
        return self.tepm.scanned

    # ------------------------------------------------------------------ seeding, reset, hand-made layouts
    def seed(self, seeds) -> None:
        """Give every copy a fresh generator. ``seeds``: one int (copy i gets ``seed + i``), a list, or None."""
        self.draws.seed(seeds)

    def reset(self, indices=None) -> None:
        """Start new episodes in the given copies (all when None), drawing layouts from their generators:
        obstacles and targets on distinct cells outside the base's 3 × 3 neighbourhood, the UAVs on the base,
        b = prior, nothing scanned, the obstacles inside the base's LSFV window known."""
        cfg, g = self.config, self.geometry
        idx = np.arange(self.n_copies) if indices is None else np.atleast_1d(np.asarray(indices, dtype=np.intp))
        self.draws.rewind(idx)
        gens = self.draws.generators
        layout = np.stack([gens[i].choice(g.placeable, size=cfg.n_obstacles + cfg.n_targets, replace=False) for i in idx])
        self.obstacles.place(idx, layout[:, : cfg.n_obstacles])
        self.targets.place(idx, layout[:, cfg.n_obstacles :])
        self.uav_cell[idx] = g.base_cell
        self.uav_xy[idx] = cfg.base
        self.obstacles.discover(self.uav_cell[idx], idx)
        self.tepm.reset(idx, self.obstacles.known)
        self.t[idx] = 0
        self.total_entropy[idx] = self.tepm.total_entropy()[idx]
        self.tally.reset(idx)
        if self.followed is not None:
            self.followed.start(idx, self.tepm.belief32[:, : self.n_cells])

    def place(self, i: int, *, obstacles=None, targets=None, uavs=None) -> None:
        """Lay out copy ``i`` by hand (for crafted scenarios, tests and tools), after :meth:`reset`.

        :param obstacles: (x, y) cells of the obstacles, or None to keep them
        :param targets: (x, y) cells of the targets (``n_targets`` of them, on free distinct cells), or None
        :param uavs: (x, y) cells of the UAVs (``n_uavs`` of them), or None
        Targets become STATIONARY, unfound, with all their escape attempts; the known obstacles are those
        inside the UAVs' LSFV windows; the belief map, scans and metrics are left as they are.
        """
        g, idx = self.geometry, np.array([i])
        if obstacles is not None:
            self.obstacles.place(idx, g.cells(obstacles, "obstacles")[None, :])
        else:
            self.obstacles.forget(idx)
        if targets is not None:
            cells = g.cells(targets, "targets", self.n_targets)
            if len(set(cells.tolist())) != len(cells) or self.obstacles.true[i, cells].any():
                raise ValueError("place: targets must stand on distinct cells without obstacles.")
            self.targets.place(idx, cells[None, :])
        if uavs is not None:
            self.uav_cell[i] = g.cells(uavs, "uavs", self.n_uavs)
            self.uav_xy[i] = g.cell_xy[self.uav_cell[i]]
        self.obstacles.discover(self.uav_cell[idx], idx)
        self.targets.refresh_reports(idx)
        self.tepm.redraw_lsfv(idx, self.obstacles.known)

    # ------------------------------------------------------------------ one step (docs/environment.md, "One step")
    def check_actions(self, actions) -> np.ndarray:
        """Validate a batch of actions, shape (n_copies, n_uavs), integers in [0, 8]; returns an int array."""
        return check_actions(actions, (self.n_copies, self.n_uavs), "(copies, UAVs)")

    def step(self, actions) -> tuple[np.ndarray, np.ndarray]:
        """Advance every copy one step. Returns (reward (n_copies,), done (n_copies,)); done = truncated."""
        a = self.check_actions(actions)
        draws = self.draws.next()
        U, D, T = self.n_uavs, self.disc_size, self.n_targets
        self.t += 1
        collisions = self._move(a)
        ascended = self._local_ascent()
        discs = self.geometry.scan_disc[self.uav_cell] + self._row_start[:, :, None] if self._own_split else None
        h_before = self.tepm.entropy.reshape(-1)[discs] if self._own_split else None
        scanned = self._scan(draws[:, : U * D])
        n_first, n_again, n_false, n_before = self._events(scanned, ascended)
        if self._own_split:  # the UAVs' shares read the targets' cells before they move
            self.uav_reward = self._shares(discs, h_before, collisions)
        escapes = self._targets_react(draws[:, U * D : U * D + T], draws[:, U * D + T :])
        n_coll = collisions.sum(axis=1)
        reward = self._reward(n_first, n_again, n_coll)
        if self._own_split:  # what the ascent changed (with GCLA) is no UAV's scan: an equal part each
            self.uav_reward += ((reward - self.uav_reward.sum(axis=1)) / U)[:, None]
            if self._team_share:  # (1 - w) of its own share, w of the team's mean: the shares still sum to R
                self.uav_reward = (1.0 - self._team_share) * self.uav_reward + (self._team_share / U) * reward[:, None]
        self.step_first, self.step_again, self.step_false, self.step_collisions = n_first, n_again, n_false, collisions
        tally = self.tally
        tally.reward += reward
        tally.collisions += n_coll
        tally.first += n_first
        tally.again += n_again
        tally.false_alarms += n_false
        tally.first_before_escape += n_before
        tally.escapes += escapes
        if self.followed is not None:  # from the last observation's belief map to this one's
            self.followed.step(np.ones(self.n_copies, dtype=bool), self.tepm.belief32[:, : self.n_cells], self.uav_cell)
        return reward, self.t >= self.config.max_steps

    def _move(self, actions: np.ndarray) -> np.ndarray:
        """Phase 1: every UAV takes its move, clipped at the border (Eq. 4). Returns which UAVs are now within
        ``d_safe`` of a true obstacle, known or not (Eq. 5), (n_copies, n_uavs)."""
        self.uav_cell = self.geometry.move[self.uav_cell, actions]
        self.uav_xy = self.geometry.cell_xy[self.uav_cell]
        return self.obstacles.collide.reshape(-1)[self.uav_cell + self._row_start]

    def _local_ascent(self) -> np.ndarray | None:
        """Phase 2 (GCLA, §3.2.2, Eq. 15 as docs/environment.md, "Readings of the paper" reads it): for
        ``ascent_steps`` steps after target j's first search at cell c, every cell within Chebyshev distance
        n_c of c relaxes towards the maximum uncertainty, b ← p_max + (b − p_max) · e^(−τ·k), k the steps since
        that search. Several active ascents apply one after another in target order. Returns the flat cells
        changed (None: none)."""
        cfg, tg = self.config, self.targets
        if not cfg.gcla or cfg.ascent_steps == 0 or not tg.found.any():
            return None
        k = self.t[:, None] - tg.first_search_step
        active = tg.found & (k >= 1) & (k <= cfg.ascent_steps)
        if not active.any():
            return None
        changed = []
        for j in np.flatnonzero(active.any(axis=0)):
            rows = np.flatnonzero(active[:, j])
            area = self.geometry.ascent_area[tg.first_search_cell[rows, j]]
            changed.append(self.tepm.relax(rows, area, np.exp(-cfg.ascent_rate * k[rows, j]), self.obstacles.known))
        return np.concatenate(changed)

    def _scan(self, scan_draws: np.ndarray) -> np.ndarray:
        """Phase 3: every UAV scans each cell of its disc once and Eq. 2 updates b (:meth:`TEPM.scan`); the
        report is "target" with the cell's ``report_prob`` (truthful: 1 over a stationary target, 0 over an
        empty cell; over an escaping target ``escape_detect_prob``; with ``sensor_noise``, p and 1 − p).
        Obstacles within a UAV's LSFV window become known to all. Returns the flat cells scanned."""
        rows, found = self.obstacles.discover(self.uav_cell)
        if rows.size:
            self.tepm.mark_obstacles(rows, found)
        return self.tepm.scan(self.uav_cell, scan_draws, self.targets.report_prob, self.obstacles.known)

    def _events(self, scanned: np.ndarray, ascended: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """Phase 4 (Eq. 11): target j is first searched the first time its cell, scanned this step, has b > ε;
        searched again, once per escape, when an escape has moved it off its last searched cell. A false
        alarm is a cell without a target whose b rose above ε this step (counted, not rewarded).
        Returns per copy (first searches, searches again, false alarms, first searches before any escape)."""
        eps, tg = self.config.confirm_threshold, self.targets
        at = tg.cell + self._row_start
        seen = self.tepm.scanned_this_step(at) & (self.tepm.flat[at] > eps)
        tg.searched_now = None
        n_first, n_again, n_before = tg.record_searches(seen, self.t) if seen.any() else (self._zeros,) * 3
        changed = scanned if ascended is None else np.concatenate([scanned, ascended])
        return n_first, n_again, self._false_alarms(changed), n_before

    def _false_alarms(self, changed: np.ndarray) -> np.ndarray:
        """Per copy: cells without a target among the flat ``changed`` whose b is above ε now and was not."""
        C = self.n_cells
        risen = self.tepm.risen_above_threshold(changed)
        if not risen.size:
            return self._zeros
        risen = risen[(self.targets.at.reshape(-1)[risen] < 0) & (risen % (C + 1) != C)]
        return np.bincount(np.unique(risen) // (C + 1), minlength=self.n_copies)

    def _targets_react(self, flee_draws: np.ndarray, direction_draws: np.ndarray) -> np.ndarray:
        """Phase 5: alerted stationary targets start one escape; escaping targets move on (see
        :meth:`EscapeTargets.react`). Returns per copy the escapes whose target made its first move."""
        if not self.n_targets:
            return self._zeros
        near = self.geometry.alert_disc[self.uav_cell]
        return self.targets.react(near, flee_draws, direction_draws, self.obstacles.true)

    def _reward(self, n_first: np.ndarray, n_again: np.ndarray, n_coll: np.ndarray) -> np.ndarray:
        """Phase 6, Eq. 10, shared by the UAVs: R = ω1·J_T + ω2·J_E + ω3·J_C with J_T = r_t1·first + r_t2·again,
        J_E = Σ H(b) at the step's start − Σ H(b) at its end (Eq. 13: the ascent's rise a cost, the scans'
        fall a gain) and J_C = r_c·(UAVs in collision, ``n_coll`` per copy) (Eq. 14)."""
        total = self.tepm.total_entropy()
        info_gain = self.total_entropy - total
        self.total_entropy = total
        w1_r1, w1_r2, w2, w3_rc = self._reward_coef
        reward = w1_r1 * n_first + w1_r2 * n_again + w2 * info_gain + w3_rc * n_coll
        self.step_info_gain = info_gain
        return reward

    def _shares(self, discs: np.ndarray, h_before: np.ndarray, collisions: np.ndarray) -> np.ndarray:
        """With ``reward_split`` "own", each UAV's share of this step's R, (n_copies, n_uavs)
        (docs/environment.md, "Reward and metrics"), before the ascent's part: ω2 × the entropy its disc's cells lost, a cell
        scanned by k UAVs split k ways; r_t1 or r_t2 of each target searched, split among the UAVs whose disc
        holds it; r_c for its own collision. ``discs``: the flat cells of the scans (n_copies, n_uavs, disc),
        ``h_before``: their H(b) before the scans."""
        w1_r1, w1_r2, w2, w3_rc = self._reward_coef
        flat = discs.reshape(-1)
        lost = h_before - self.tepm.entropy.reshape(-1)[discs]
        lost[discs % (self.n_cells + 1) == self.n_cells] = 0.0  # the sink: off the map
        scans = np.bincount(flat, minlength=self.tepm.entropy.size)[discs]
        share = w2 * (lost / scans).sum(axis=2) + w3_rc * collisions
        searched = self.targets.searched_now
        if searched is not None:
            value = w1_r1 * searched[0] + w1_r2 * searched[1]  # (n_copies, n_targets)
            gap = self.uav_xy[:, :, None, :] - self.geometry.cell_xy[self.targets.cell][:, None, :, :]
            holds = ((gap**2).sum(axis=3) <= self.config.detect_radius**2 + 1e-9) & (value > 0)[:, None, :]
            share += (holds * (value / np.maximum(holds.sum(axis=1), 1))[:, None, :]).sum(axis=2)
        return share

    def uav_rewards(self, reward: np.ndarray) -> np.ndarray:
        """Each UAV's reward of the last step, (n_copies, n_uavs): the team's ``reward`` (from :meth:`step`) for
        every UAV, or with ``reward_split`` "own" its share (the shares of a copy sum to its reward)."""
        if self._own_split:
            return self.uav_reward
        return np.repeat(np.asarray(reward)[:, None], self.n_uavs, axis=1)

    # ---------------------------------------------- observations (docs/environment.md, "Observation and state")
    def observations(self) -> np.ndarray:
        """Flat observation of every UAV, (n_copies, n_uavs, obs_size) float32 (Eq. 9; Eq. 16 with GCLA), in
        the parts of :class:`~sb3_mets.envs.layout.ObservationLayout`."""
        B, U, C, sl = self.n_copies, self.n_uavs, self.n_cells, self._obs_slices
        out = np.empty((B, U, self.obs_layout.size), dtype=np.float32)
        out[:, :, sl["belief"]] = self.tepm.belief32[:, None, :C]
        out[:, :, sl["lsfv"]] = self.tepm.windows(self.uav_xy)
        if "zones" in sl:
            out[:, :, sl["zones"]] = (self.tepm.entropy[:, :C] @ self.geometry.zones)[:, None, :]
        loc = self.uav_xy.reshape(B, 2 * U) * self._loc_scale
        out[:, :, self._loc_slice] = loc[:, self._loc_columns]
        if "agent_id" in sl:  # one-hot agent index (ours, off by default: docs/environment.md, "Readings of the paper")
            out[:, :, sl["agent_id"]] = np.eye(U, dtype=np.float32)
        return out

    def observe(self) -> np.ndarray | dict[str, np.ndarray]:
        """Every UAV's observation as ``obs_type`` says, (n_copies, n_uavs, ...): the flat one
        (:meth:`observations`), with the agent-specific state images (``"dict"``), the ego observation
        (``"ego"``), or it with the team's map (``"ego_dict"``: ``state`` = :func:`~sb3_mets.envs.ego.team_map`, the
        same for every UAV of a copy, then with ``ego_agent_state`` the UAV's own ego observation)."""
        kind = self.config.obs_type
        if kind == "flat":
            return self.observations()
        if kind == "dict":
            return {"obs": self.observations(), "state": self.agent_states()}
        table = map_table(self)
        ego = ego_observations(self, self.ego_layout, table)
        if kind == "ego":
            return ego
        team = np.broadcast_to(team_map(self, self.ego_layout, table)[:, None, :], (*ego.shape[:2], self.ego_layout.team_size))
        if self.ego_layout.agent_state:  # agent-specific: each UAV's critic input also holds what it sees
            return {"obs": ego, "state": np.concatenate([team, ego], axis=2)}
        return {"obs": ego, "state": team}

    def _fill_map_planes(self, out: np.ndarray, layout: StateLayout) -> None:
        """The planes every UAV shares (belief, entropy, known obstacles, scanned, time left, [true targets])
        into ``out`` (n_copies, [n_uavs,] planes, cells)."""
        C = self.n_cells
        expand = (slice(None),) + (None,) * (out.ndim - 3)  # broadcast over a UAV axis when there is one
        tepm = self.tepm
        out[..., layout.index("belief"), :] = tepm.belief32[:, :C][expand]
        out[..., layout.index("entropy"), :] = tepm.entropy[:, :C][expand]
        out[..., layout.index("known_obstacles"), :] = self.obstacles.known[:, :C][expand]
        out[..., layout.index("scanned"), :] = self.scanned[:, :C][expand]
        out[..., layout.index("time_left"), :] = (1.0 - self.t / self.config.max_steps)[expand + (None,)]
        if "true_targets" in layout.planes:
            out[..., layout.index("true_targets"), :] = (self.targets.at[:, :C] >= 0)[expand]

    def shared_state(self) -> np.ndarray:
        """The team's global state, (n_copies, planes, N_x, N_y) float32, in the planes of
        ``StateLayout.of(config, team=True)`` (``uavs``: 1 where a UAV is; the PettingZoo ``state()``)."""
        B, C, layout = self.n_copies, self.n_cells, self.team_layout
        out = np.empty((B, layout.n_planes, C), dtype=np.float32)
        self._fill_map_planes(out, layout)
        uavs = out[:, layout.index("uavs")]
        uavs.fill(0.0)
        uavs[np.arange(B)[:, None], self.uav_cell] = 1.0
        return out.reshape(B, layout.n_planes, self.nx, self.ny)

    def agent_states(self) -> np.ndarray:
        """Agent-specific global state images, (n_copies, n_uavs, planes, N_x, N_y) float32
        (docs/environment.md, "Observation and state"), in the planes of
        :class:`~sb3_mets.envs.layout.StateLayout`: ``this_uav`` and ``other_uavs`` differ per UAV. Values lie
        in [0, 1]."""
        B, U, C, layout = self.n_copies, self.n_uavs, self.n_cells, self.state_layout
        out = np.empty((B, U, layout.n_planes, C), dtype=np.float32)
        self._fill_map_planes(out, layout)
        mine, others = layout.index("this_uav"), layout.index("other_uavs")
        out[:, :, mine] = 0.0
        out[:, :, others] = 0.0
        rows, agents = np.arange(B)[:, None], np.arange(U)[None, :]
        out[rows, agents, mine, self.uav_cell] = 1.0
        for j in range(U):  # UAV j's cell, in every other UAV's image
            out[rows, np.flatnonzero(np.arange(U) != j)[None, :], others, self.uav_cell[:, j : j + 1]] = 1.0
        return out.reshape(B, U, layout.n_planes, self.nx, self.ny)

    def team_plan(self) -> TeamPlan:
        """The greedy planner's plan of every team now (:func:`~sb3_mets.envs.team_plan.plan_in_turns`): the UAVs
        in index order, a move unsafe where it ends within ``d_safe`` of a known obstacle, H(b) of the belief as
        the observations carry it and the sightings (so that the planned moves are the planner's on the flat
        observation)."""
        added = self.followed.now() if self.followed is not None else ()
        h = plan_values(self.tepm.belief32[:, : self.n_cells], self.config, *added)
        unsafe = self._unsafe_moves()
        return plan_in_turns(h, self.uav_xy, unsafe, self.geometry.scan_disc, self.geometry.cell_xy, (self.nx, self.ny))

    def _unsafe_moves(self) -> np.ndarray:
        """(n_copies, n_uavs, 9) bool: each move ends within ``d_safe`` of a known obstacle ("stay" included)."""
        cells = self.geometry.move[self.uav_cell] + self._row_start[:, :, None]  # (B, U, 9) each move's cell
        return self.obstacles.known_unsafe.reshape(-1)[cells]

    def action_masks(self) -> np.ndarray:
        """Per UAV, the moves allowed by the known obstacles, (n_copies, n_uavs, 9) bool: a move is masked when
        it would end within ``d_safe`` of a known obstacle (the UAVs cannot know the others); "stay" is always
        allowed. What sb3-contrib's MaskablePPO reads (``action_masks()``), and ``mask_known_obstacles``."""
        allowed = ~self._unsafe_moves()
        allowed[..., 8] = True
        return allowed

    # ------------------------------------------------------------------ metrics and views
    def metrics(self, i: int) -> dict[str, float]:
        """The episode metrics (docs/environment.md, "Reward and metrics") of copy ``i`` so far."""
        return self.metrics_of(np.array([i]))[0]

    def metrics_of(self, idx: np.ndarray) -> list[dict[str, float]]:
        """:meth:`metrics` of copies ``idx``, computed together (the native VecEnv ends many episodes at once)."""
        coverage = self.scanned[idx, : self.n_cells].mean(axis=1).tolist()
        columns = [
            a[idx].tolist()
            for a in (
                self.tally.reward,
                self.tally.collisions,
                self.tally.first,
                self.tally.again,
                self.tally.escapes,
                self.tally.first_before_escape,
                self.tally.false_alarms,
                self.t,
            )
        ]
        out = []
        for cov, reward, coll, first, again, escapes, before, false, length in zip(coverage, *columns):
            out.append(
                {
                    "episode_reward": float(reward),
                    "coverage_rate": cov,
                    "collisions": coll,
                    "first_searches": first,
                    "searches_again": again,
                    "repeat_ratio": again / first if first else 0.0,
                    "escapes": escapes,
                    "first_before_escape": before,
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
        return self.core.grid(self.core.tepm.belief)[self.copy_index]

    @property
    def uav_cells(self) -> np.ndarray:
        """(n_uavs, 2) UAV cells (x, y)."""
        return _readonly(self.core.uav_xy[self.copy_index])

    @property
    def target_cells(self) -> np.ndarray:
        """(n_targets, 2) target cells (x, y)."""
        return _readonly(self.core.targets.xy[self.copy_index])

    @property
    def target_states(self) -> np.ndarray:
        """(n_targets,) 0 = STATIONARY, 1 = ESCAPING."""
        return _readonly(self.core.targets.state[self.copy_index])

    @property
    def targets_found(self) -> np.ndarray:
        """(n_targets,) whether each target has been first searched."""
        return _readonly(self.core.targets.found[self.copy_index])

    @property
    def known_obstacles(self) -> np.ndarray:
        """(N_x, N_y) obstacles the UAVs have sensed."""
        return self.core.grid(self.core.obstacles.known)[self.copy_index]

    @property
    def true_obstacles(self) -> np.ndarray:
        """(N_x, N_y) all obstacles."""
        return self.core.grid(self.core.obstacles.true)[self.copy_index]

    @property
    def scanned_mask(self) -> np.ndarray:
        """(N_x, N_y) cells scanned at least once this episode."""
        return self.core.grid(self.core.scanned)[self.copy_index]

    @property
    def step_count(self) -> int:
        return int(self.core.t[self.copy_index])

    def metrics(self) -> dict[str, float]:
        """The episode metrics (docs/environment.md, "Reward and metrics") so far."""
        return self.core.metrics(self.copy_index)

    def action_masks(self) -> np.ndarray:
        """(n_uavs, 9) the moves each UAV may take without ending within ``d_safe`` of a known obstacle, in
        agent order (see :meth:`METSCore.action_masks`)."""
        return self.core.action_masks()[self.copy_index]


class CopyView(CopyViews):
    """The views of copy ``i`` of ``core`` (what the native VecEnv's ``get_attr`` reads per slot)."""

    def __init__(self, core: METSCore, i: int) -> None:
        self.core, self.copy_index = core, i

    @property
    def config(self) -> METSConfig:
        return self.core.config
