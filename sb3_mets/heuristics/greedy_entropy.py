"""The greedy entropy planner (docs/environment.md, "Learners"): each UAV takes the move whose sensor footprint holds the most
uncertainty, keeping ``d_safe`` from known obstacles and heading for unexplored cells when nothing near
is left to learn.

UAVs of one env copy plan in agent order: the cells a UAV will scan are counted as explored for the UAVs
after it, so the team spreads out instead of flying as one. The scoring is the team plan's
(:func:`~sb3_mets.envs.team_plan.plan_in_turns`), which the ego observation's plan part reads too; with
``plan_sighting_bonus`` or ``plan_escape_bonus`` the planner follows the sightings or the escape cue from one
observation to the next, as the core does (:class:`~sb3_mets.envs.sightings.FollowedMaps`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_mets.envs.geometry import GridGeometry
from sb3_mets.envs.sightings import FollowedMaps
from sb3_mets.envs.team_plan import next_cells, plan_in_turns, plan_values
from sb3_mets.heuristics.base import HeuristicPolicy

__all__ = ["GreedyEntropy"]


class GreedyEntropy(HeuristicPolicy):
    """Greedy entropy reduction with obstacle keep-out, made from the VecEnv: ``GreedyEntropy(venv)``."""

    label = "greedy_entropy (planner)"

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        cfg = self.config
        geometry = GridGeometry(cfg)
        self._disc = geometry.scan_disc  # footprint of each cell
        self._xy = geometry.cell_xy
        self._half = cfg.obstacle_radius
        self._win = 2 * cfg.obstacle_radius + 1
        self._geometry = geometry
        self._followed: FollowedMaps | None = None  # with the plan's bonuses: per copy, from its observations
        self._starts: np.ndarray | None = None

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        self._starts = None if episode_start is None else np.asarray(episode_start, dtype=bool)
        return super().predict(observation, state, episode_start, deterministic)

    def _follow(self, belief: np.ndarray, own: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The sightings and the escape cue's candidates ((n, C) bool, or None without their bonus) of the copies
        whose belief maps are ``belief`` (n, C) and UAV cells ``own`` (n, U, 2) now, followed since the last call;
        a copy starts again at its episode's start: ``episode_start`` of its first UAV, or a belief map at the prior
        everywhere (a reset's, for a caller that passes no ``episode_start``)."""
        cfg = self.config
        if not (cfg.plan_sighting_bonus or cfg.plan_escape_bonus):
            return None, None
        n = len(belief)
        if self._followed is None or self._followed.n != n:
            self._followed = FollowedMaps(cfg, self._geometry, n, belief)
        else:
            starts = (belief == np.float32(cfg.prior)).all(axis=1)
            if self._starts is not None:
                starts |= self._starts[:: self.n_uavs]
            self._followed.step(~starts, belief, own[..., 0] * cfg.grid_size[1] + own[..., 1])
            self._followed.start(np.flatnonzero(starts), belief)
        return self._followed.now()

    def _act(self, flat: np.ndarray) -> np.ndarray:
        cfg, U = self.config, self.n_uavs
        if len(flat) % U:
            raise ValueError(f"{len(flat)} observations are not whole teams of {U} UAVs (one slot per UAV, by copy).")
        teams = flat.reshape(-1, U, flat.shape[1])
        n = len(teams)
        own = self._cells(flat, "own_cell").reshape(n, U, 2)
        belief = teams[:, 0, self.layout["belief"]].astype(np.float32)  # as the core keeps it
        h = plan_values(belief, cfg, *self._follow(belief, own))  # (n, C + 1), sink 0
        lsfv = teams[:, :, self.layout["lsfv"]].reshape(n, U, self._win, self._win)
        nxt = next_cells(own, cfg.grid_size)
        unsafe = self._unsafe(lsfv.reshape(n * U, self._win, self._win), own.reshape(-1, 2), nxt.reshape(-1, 9, 2))
        unsafe = unsafe.reshape(n, U, 9)
        return plan_in_turns(h, own, unsafe, self._disc, self._xy, cfg.grid_size).moves.reshape(-1)

    def _unsafe(self, lsfv: np.ndarray, own: np.ndarray, nxt: np.ndarray) -> np.ndarray:
        """(n, 9) whether each candidate cell lies within d_safe of a known obstacle seen in the LSFV."""
        cfg = self.config
        nx, ny = cfg.grid_size
        half = self._half
        n = len(own)
        # known obstacle cells = -1 entries of the LSFV that lie on the map
        ox = own[:, 0, None, None] + np.arange(-half, half + 1)[None, :, None]
        oy = own[:, 1, None, None] + np.arange(-half, half + 1)[None, None, :]
        on_map = (ox >= 0) & (ox < nx) & (oy >= 0) & (oy < ny)
        obstacle = (lsfv <= -0.5) & on_map  # (n, win, win)
        dx = nxt[:, :, 0, None, None] - ox[:, None]  # (n, 9, win, win)
        dy = nxt[:, :, 1, None, None] - oy[:, None]
        near = (dx * dx + dy * dy) <= cfg.d_safe**2 + 1e-9
        return (near & obstacle[:, None]).reshape(n, 9, -1).any(-1)
