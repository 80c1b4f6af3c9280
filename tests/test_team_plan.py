"""The team's greedy plan (docs/environment.md, "The team's plan"): one scoring for the greedy planner and the ego
observation's plan part, the UAVs of a team planned in turn."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mets.envs import METSConfig, mets_v1
from sb3_mets.envs.belief import entropy
from sb3_mets.envs.core import METSCore
from sb3_mets.envs.ego import PLAN_PARTS, EgoLayout
from sb3_mets.envs.geometry import ACTION_DELTAS
from sb3_mets.envs.team_plan import nearest_distance
from sb3_mets.heuristics import GreedyEntropy

SCENARIOS = [
    {},
    {"n_uavs": 8, "grid_size": (40, 40), "n_targets": 40, "n_obstacles": 60, "max_steps": 100},
    {"n_uavs": 2, "grid_size": (15, 15), "n_targets": 6, "n_obstacles": 8},
    {"n_uavs": 4, "grid_size": (9, 13), "base": (4, 6)},
    {"n_uavs": 6, "plan_sighting_bonus": 5.0},
    {"n_uavs": 3, "grid_size": (30, 30), "n_targets": 22, "plan_sighting_bonus": 2.0, "gcla": True},
    {"n_uavs": 6, "plan_sighting_bonus": 5.0, "plan_escape_bonus": 0.25},
    {"n_uavs": 4, "plan_escape_bonus": 1.0, "gcla": True},
]


@pytest.mark.parametrize("kwargs", SCENARIOS)
def test_the_cores_plan_is_the_greedy_planners_move(kwargs):
    """Read from the core's state, the planned moves are the planner's on the flat observation, along flights
    that half follow the plan and half move at random."""
    cfg = METSConfig(**kwargs)
    core = METSCore(cfg, 3)
    core.seed([5, 6, 7])
    core.reset()
    planner = GreedyEntropy(cfg)
    rng = np.random.default_rng(0)
    for _ in range(cfg.max_steps - 1):
        flat = core.observations()
        expected = planner.predict(flat.reshape(-1, flat.shape[-1]))[0].reshape(3, -1)
        planned = core.team_plan().moves
        np.testing.assert_array_equal(planned, expected)
        core.step(np.where(rng.random(planned.shape) < 0.5, planned, rng.integers(9, size=planned.shape)))


def test_the_nearest_distance_is_the_chebyshev_minimum():
    rng = np.random.default_rng(3)
    nx, ny = 13, 7
    xy = np.stack(np.divmod(np.arange(nx * ny), ny), axis=1)
    todo = rng.random((5, nx * ny)) < np.array([0.0, 0.01, 0.05, 0.3, 1.0])[:, None]
    cells = np.stack([rng.integers(nx, size=(5, 9)), rng.integers(ny, size=(5, 9))], axis=-1)
    got = nearest_distance(todo, cells, (nx, ny))
    for i in range(5):
        for k in range(9):
            d = np.abs(xy[todo[i]] - cells[i, k]).max(axis=1)
            assert got[i, k] == (d.min() if len(d) else 0)


def test_each_uav_scores_the_cells_its_predecessors_leave():
    """The first UAV's gain of a move is the entropy over that move's footprint; the second's leaves out the
    cells the first's planned scan covers."""
    env = mets_v1.parallel_env(obs_type="ego", ego_plan=True, n_uavs=2)
    env.reset(seed=1)
    core = env.core
    core.place(0, uavs=[(6, 6), (7, 6)])
    plan = core.team_plan()
    h = entropy(core.tepm.belief32[0, : core.n_cells].astype(np.float64)).reshape(core.nx, core.ny)
    disc = core.geometry.scan_offsets

    def footprint(cell):
        return {(cell[0] + dx, cell[1] + dy) for dx, dy in disc if 0 <= cell[0] + dx < core.nx and 0 <= cell[1] + dy < core.ny}

    first_scan = footprint(np.array([6, 6]) + ACTION_DELTAS[plan.moves[0, 0]])
    for move, delta in enumerate(ACTION_DELTAS):
        cells = footprint(np.array([6, 6]) + delta)
        assert plan.gain[0, 0, move] == pytest.approx(sum(h[c] for c in cells))
        cells = footprint(np.array([7, 6]) + delta) - first_scan
        assert plan.gain[0, 1, move] == pytest.approx(sum(h[c] for c in cells))


def test_the_ego_observation_carries_the_plan():
    cfg = METSConfig(obs_type="ego", ego_plan=True, n_uavs=5, grid_size=(30, 30))
    layout = EgoLayout.of(cfg)
    assert layout.size == EgoLayout.of(METSConfig(obs_type="ego")).size + 9 * len(PLAN_PARTS)
    env = mets_v1.parallel_env(config=cfg)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(2)
    for _ in range(6):
        obs, *_ = env.step({a: int(rng.integers(9)) for a in env.agents})
    plan = env.core.team_plan()
    part = np.stack([obs[a] for a in env.agents])[:, layout.slices()["plan"]].reshape(5, len(PLAN_PARTS), 9)
    np.testing.assert_allclose(part[:, 0], plan.gain[0] / len(env.core.geometry.scan_offsets), rtol=1e-6)
    np.testing.assert_allclose(part[:, 1], np.minimum(plan.distance[0] / 40, 1), rtol=1e-6)
    np.testing.assert_array_equal(part[:, 2].argmax(axis=1), plan.moves[0])
    assert part[:, 2].sum() == 5 and (part >= 0).all() and (part <= 1).all()
    assert env.observation_space(env.agents[0]).shape == (layout.size,)


def test_the_plan_is_refused_unless_true_or_false():
    with pytest.raises(ValueError, match="ego_plan=.* is invalid; allowed: True or False"):
        METSConfig(obs_type="ego", ego_plan=1)
