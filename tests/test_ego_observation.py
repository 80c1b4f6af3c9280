"""The ego observation (docs/environment.md, "The ego observation"): block means around each UAV at each scale,
the same shape for every team and map, blind to the UAVs' order."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mets.envs import METSConfig, mets_v1
from sb3_mets.envs.ego import PLANES, SCALARS, TEAM_PLANES, EgoLayout
from sb3_mets.envs.mets_v1 import observation_space_for

SCENARIOS = [
    {},
    {"n_uavs": 2, "grid_size": (15, 15), "n_targets": 6, "n_obstacles": 8},
    {"n_uavs": 6, "grid_size": (30, 30), "n_targets": 22, "n_obstacles": 34, "max_steps": 75},
    {"n_uavs": 8, "grid_size": (40, 40), "n_targets": 40, "n_obstacles": 60, "max_steps": 100, "ego_scales": (1, 5)},
    {"n_uavs": 3, "grid_size": (9, 13), "ego_canvas": 5, "base": (4, 6)},
]


def reference(env, u: int) -> np.ndarray:
    """UAV ``u``'s ego observation, block by block and cell by cell."""
    cfg, core = env.config, env.core
    nx, ny = cfg.grid_size
    maps = {
        "belief": env.belief_map,
        "entropy": core.grid(core.tepm.entropy)[0],
        "known_obstacles": env.known_obstacles,
        "scanned": env.scanned_mask,
    }
    me = tuple(env.uav_cells[u])
    others = [tuple(c) for i, c in enumerate(env.uav_cells) if i != u]
    K = cfg.ego_canvas
    planes = np.zeros((len(cfg.ego_scales), len(PLANES), K, K))
    for k, s in enumerate(cfg.ego_scales):
        for i in range(K):
            for j in range(K):
                x0, y0 = me[0] + (i - K // 2) * s - s // 2, me[1] + (j - K // 2) * s - s // 2
                cells = [(x, y) for x in range(x0, x0 + s) for y in range(y0, y0 + s) if 0 <= x < nx and 0 <= y < ny]
                for p, name in enumerate(PLANES):
                    if name == "on_map":
                        planes[k, p, i, j] = len(cells) / s**2
                    elif name == "teammates":
                        planes[k, p, i, j] = any(c in cells for c in others)
                    else:
                        planes[k, p, i, j] = sum(float(maps[name][c]) for c in cells) / s**2
    t, steps = env.step_count, cfg.max_steps
    scalars = [
        1 - t / steps,
        min((steps - t) / 100, 1),
        env.scanned_mask.mean(),
        min(cfg.n_uavs / 8, 1),
        min(max(nx, ny) / 40, 1),
        u / max(cfg.n_uavs - 1, 1),
    ]
    return np.concatenate([planes.ravel(), scalars])


@pytest.mark.parametrize("kwargs", SCENARIOS)
def test_every_block_is_the_mean_of_its_cells(kwargs):
    env = mets_v1.parallel_env(obs_type="ego", **kwargs)
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(0)
    for step in range(12):
        if step in (0, 11):
            for u, agent in enumerate(env.agents):
                np.testing.assert_allclose(obs[agent], reference(env, u), atol=1e-6)
        obs, *_ = env.step({a: int(rng.integers(9)) for a in env.agents})


def team_reference(env) -> np.ndarray:
    """The team map, block by block and cell by cell."""
    cfg, core = env.config, env.core
    nx, ny = cfg.grid_size
    K = cfg.ego_canvas
    s = -(-max(nx, ny) // K)
    maps = {
        "belief": env.belief_map,
        "entropy": core.grid(core.tepm.entropy)[0],
        "known_obstacles": env.known_obstacles,
        "scanned": env.scanned_mask,
    }
    uavs = [tuple(c) for c in env.uav_cells]
    planes = np.zeros((len(TEAM_PLANES), K, K))
    for i in range(K):
        for j in range(K):
            x0, y0 = i * s + (nx - K * s) // 2, j * s + (ny - K * s) // 2
            cells = [(x, y) for x in range(x0, x0 + s) for y in range(y0, y0 + s) if 0 <= x < nx and 0 <= y < ny]
            for p, name in enumerate(TEAM_PLANES):
                if name == "on_map":
                    planes[p, i, j] = len(cells) / s**2
                elif name == "uavs":
                    planes[p, i, j] = sum(u in cells for u in uavs) / len(uavs)
                else:
                    planes[p, i, j] = sum(float(maps[name][c]) for c in cells) / s**2
    return np.concatenate([planes.ravel(), reference(env, 0)[-len(SCALARS) : -1]])


@pytest.mark.parametrize("kwargs", SCENARIOS)
def test_the_team_map_holds_the_whole_map_in_blocks(kwargs):
    env = mets_v1.parallel_env(obs_type="ego_dict", **kwargs)
    obs, _ = env.reset(seed=6)
    rng = np.random.default_rng(1)
    for _ in range(9):
        obs, *_ = env.step({a: int(rng.integers(9)) for a in env.agents})
    for agent in env.agents:
        np.testing.assert_allclose(obs[agent]["state"], team_reference(env), atol=1e-6)
        np.testing.assert_allclose(obs[agent]["obs"], reference(env, env.agent_name_mapping[agent]), atol=1e-6)


def test_the_shape_depends_on_neither_the_team_nor_the_map():
    sizes = {observation_space_for(METSConfig(obs_type="ego", **kw)).shape for kw in SCENARIOS[:3]}
    assert sizes == {(EgoLayout.of(METSConfig()).size,)} == {(3 * len(PLANES) * 11 * 11 + len(SCALARS),)}
    states = {observation_space_for(METSConfig(obs_type="ego_dict", **kw))["state"].shape for kw in SCENARIOS[:3]}
    assert states == {(len(TEAM_PLANES) * 11 * 11 + len(SCALARS) - 1,)}


def test_the_uavs_order_is_seen_only_as_their_rank():
    cells = [(3, 4), (10, 12), (15, 2)]
    seen = []
    for order in (cells, [cells[1], cells[0], cells[2]]):
        env = mets_v1.parallel_env(obs_type="ego_dict")
        env.reset(seed=2)
        env.core.place(0, uavs=order)
        obs = env.core.observe()
        seen.append(obs)
    first, swapped = seen
    np.testing.assert_array_equal(first["obs"][0, 0, :-1], swapped["obs"][0, 1, :-1])  # all but the rank
    np.testing.assert_array_equal(first["obs"][0, 2], swapped["obs"][0, 2])
    assert first["obs"][0, :, -1].tolist() == [0.0, 0.5, 1.0]
    # the state, the team's map, is the same for every UAV and every order
    team = first["state"][0]
    assert (team == team[0]).all() and np.array_equal(team, swapped["state"][0])


def test_a_lone_uav_sees_no_teammate_and_a_full_map_at_scale_one():
    env = mets_v1.parallel_env(obs_type="ego", n_uavs=1)
    obs, _ = env.reset(seed=0)
    planes = obs["uav_0"][: 3 * len(PLANES) * 121].reshape(3, len(PLANES), 11, 11)
    assert planes[:, PLANES.index("teammates")].sum() == 0
    on_map = planes[0, PLANES.index("on_map")]  # the UAV at the base (0, 0): the canvas's lower-left quarter is off the map
    assert on_map[5:, 5:].all() and not on_map[:5].any() and not on_map[:, :5].any()


@pytest.mark.parametrize(
    "key, value, allowed",
    [
        ("ego_canvas", 10, "an odd integer >= 3"),
        ("ego_scales", (3, 1), "increasing odd integers"),
        ("ego_scales", (2,), "increasing odd"),
    ],
)
def test_bad_ego_values_are_refused(key, value, allowed):
    with pytest.raises(ValueError, match=f"{key}=.* is invalid; allowed: {allowed}"):
        METSConfig(obs_type="ego", **{key: value})


def test_the_agent_specific_state_is_the_team_map_then_the_uavs_own_observation():
    env = mets_v1.parallel_env(obs_type="ego_dict", ego_agent_state=True, n_uavs=4, grid_size=(25, 25))
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(4)
    for _ in range(5):
        obs, *_ = env.step({a: int(rng.integers(9)) for a in env.agents})
    layout = EgoLayout.of(env.config)
    assert env.observation_space(env.agents[0])["state"].shape == (layout.team_size + layout.size,)
    for agent in env.agents:
        state = obs[agent]["state"]
        np.testing.assert_allclose(state[: layout.team_size], team_reference(env), atol=1e-6)
        np.testing.assert_array_equal(state[layout.team_size :], obs[agent]["obs"])
