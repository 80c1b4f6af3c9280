"""Scenario ranges (docs/environment.md, "Scenario ranges"): the scaled scenarios, the ranges' checks, and the
mixed VecEnv that draws a scenario per episode for teams of every size."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from sb3_mets.envs import METSConfig, build_vec_env
from sb3_mets.envs.core import METSCore
from sb3_mets.envs.mixed_vec_env import METSMixedVecEnv
from sb3_mets.envs.scenarios import RANGE_KEYS, ScenarioRanges, scaled_scenario

RANGES = {"n_uavs": [2, 8], "map_side": [15, 40], "target_factor": [0.5, 1.5], "step_factor": [1.0, 2.0]}
EGO = {"obs_type": "ego_dict", "scenario_ranges": RANGES}


@pytest.mark.parametrize("side", [15, 20, 30, 40])
def test_a_map_of_side_l_keeps_the_papers_densities(side):
    s = scaled_scenario(side)
    assert s["grid_size"] == (side, side)
    assert s["n_targets"] == round(10 * side**2 / 400) and s["n_obstacles"] == round(15 * side**2 / 400)
    assert s["max_steps"] == round(50 * side / 20)
    assert scaled_scenario(20) == {"grid_size": (20, 20), "n_targets": 10, "n_obstacles": 15, "max_steps": 50}
    assert scaled_scenario(20, 1.5, 2.0)["n_targets"] == 15 and scaled_scenario(20, 0.5, 2.0)["max_steps"] == 100


def test_the_ranges_default_and_round_trip_through_a_config():
    config = METSConfig(obs_type="ego", scenario_ranges={"n_uavs": [2, 4]})
    assert config.to_dict()["scenario_ranges"] == {**{k: list(v) for k, v in RANGE_KEYS.items()}, "n_uavs": [2, 4]}
    assert METSConfig(**config.to_dict()) == config and hash(config) == hash(METSConfig(**config.to_dict()))
    assert config.fixed().scenario_ranges is None and config.fixed().replace(n_uavs=5).n_uavs == 5


@pytest.mark.parametrize(
    "ranges, message",
    [
        ({"n_uav": [2, 8]}, "unknown key"),
        ({"n_uavs": [8, 2]}, r"n_uavs=\[8, 2\] is invalid; allowed: \[low, high\], integers, low <= high"),
        ({"map_side": [15.5, 20]}, "map_side"),
        ({"step_factor": [0.0, 1.0]}, "step_factor"),
    ],
)
def test_bad_ranges_are_refused(ranges, message):
    with pytest.raises(ValueError, match=message):
        METSConfig(obs_type="ego", scenario_ranges=ranges)


def test_ranges_need_the_ego_observation():
    with pytest.raises(ValueError, match="obs_type='dict' is invalid with it; allowed: 'ego', 'ego_dict'"):
        METSConfig(obs_type="dict", scenario_ranges=RANGES)


@pytest.mark.parametrize(
    "scenario, problem",
    [
        ({}, None),
        ({"n_uavs": 8, **scaled_scenario(40, 1.5, 2.0)}, None),
        ({"n_uavs": 2, "grid_size": (30, 30)}, None),  # 10 targets and 50 steps on a 30 x 30 map: in
        ({"n_uavs": 9}, "n_uavs=9 is outside the model's range 2..8"),
        ({"n_uavs": 1}, "n_uavs=1 is outside the model's range 2..8"),
        ({"grid_size": (50, 50)}, r"grid_size=\[50, 50\] is outside the model's range: square maps of side 15..40"),
        ({"grid_size": (20, 30)}, "square maps"),
        ({"max_steps": 300}, r"max_steps=300 is outside the model's range 38..200"),
    ],
)
def test_a_fixed_scenario_in_or_outside_the_ranges(scenario, problem):
    found = ScenarioRanges.of(RANGES).problem(METSConfig(**scenario))
    assert found is None if problem is None else __import__("re").search(problem, found), found


def test_team_sizes_take_every_size_in_turn():
    ranges = ScenarioRanges.of(RANGES)
    assert ranges.team_sizes(7) == [2, 3, 4, 5, 6, 7, 8] and ranges.team_sizes(9)[-2:] == [2, 3]


def _trajectory(venv, steps: int, seed: int) -> str:
    rng = np.random.default_rng(seed)
    digest = hashlib.sha256()
    obs = venv.reset()
    for _ in range(steps):
        masks = venv.env_method("action_masks")
        actions = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
        obs, rewards, dones, infos = venv.step(actions)
        for part in (obs["obs"], obs["state"], rewards, dones):
            digest.update(np.ascontiguousarray(part).tobytes())
    return digest.hexdigest()


def test_the_mixed_vec_env_repeats_from_its_seed():
    a, b, c = (build_vec_env(8, seed=s, **EGO) for s in (3, 3, 4))
    assert _trajectory(a, 120, 0) == _trajectory(b, 120, 0) != _trajectory(c, 120, 0)


def test_the_mixed_vec_env_flies_every_team_size_and_draws_scenarios_in_the_ranges():
    venv = build_vec_env(14, seed=1, **EGO).venv
    assert isinstance(venv, METSMixedVecEnv)
    assert venv.groups == [(u, 2) for u in range(2, 9)] and venv.num_envs == 2 * sum(range(2, 9))
    assert venv.team_starts.tolist() == np.concatenate([[0], np.cumsum(venv.team_sizes)[:-1]]).tolist()
    venv.reset()
    sides, lengths = set(), {}
    rng = np.random.default_rng(0)
    for _ in range(400):
        configs = [venv.group_config(g) for g in range(len(venv.groups))]
        for g, config in enumerate(configs):
            assert config.n_uavs == venv.groups[g][0] and ScenarioRanges.of(RANGES).problem(config) is None
            sides.add(config.grid_size[0])
        _, _, dones, infos = venv.step(rng.integers(0, 9, venv.num_envs))
        for g, config in enumerate(configs):
            first = venv.team_starts[sum(m for _, m in venv.groups[:g])]
            if dones[first]:
                assert infos[first]["length"] == config.max_steps and infos[first]["TimeLimit.truncated"]
                lengths.setdefault(g, []).append(config.max_steps)
    assert len(sides) > 8 and all(len(set(v)) > 1 for v in lengths.values() if len(v) > 2)


def test_a_group_steps_as_a_core_of_its_scenario():
    venv = METSMixedVecEnv(3, METSConfig(obs_type="ego_dict", scenario_ranges={"n_uavs": [4, 4]}), seed=5)
    obs = venv.reset()
    config = venv.group_config(0)
    rng = np.random.default_rng(5)  # the group's generator (seed + 0) draws its scenario, then its copies' seeds
    drawn = ScenarioRanges.of({"n_uavs": [4, 4]}).draw(rng)
    assert {k: getattr(config, k) for k in drawn} == drawn
    core = METSCore(config, 3)
    core.seed([int(v) for v in rng.integers(2**63 - 1, size=3)])
    core.reset()
    np.testing.assert_array_equal(obs["obs"], core.observe()["obs"].reshape(12, -1))
    actions = np.random.default_rng(1).integers(0, 9, (5, 12))
    for a in actions:
        obs, rewards, _, _ = venv.step(a)
        reward, _ = core.step(a.reshape(3, 4))
        np.testing.assert_allclose(rewards, np.repeat(reward, 4).astype(np.float32))
        np.testing.assert_array_equal(obs["obs"], core.observe()["obs"].reshape(12, -1))


def test_the_monitor_writes_a_row_per_team_episode(tmp_path):
    venv = build_vec_env(7, seed=2, monitor_dir=str(tmp_path), obs_type="ego", scenario_ranges={"map_side": [15, 16]})
    venv.reset()
    for _ in range(80):  # every team's first episode (at most round(50 x 16 / 20 x 2) = 80 steps) ends
        venv.step(np.full(venv.num_envs, 8))
    venv.close()
    rows = [line.split(",") for line in (tmp_path / "monitor.csv").read_text().splitlines()[2:]]
    assert len(rows) >= 7
    per_step = {int(r[1]) / int(r[-1]) for r in rows}  # l: agent-steps, the last column: the team's length
    assert per_step <= set(range(2, 9)) and len(per_step) == 7


def test_the_supersuit_path_does_not_draw_scenarios():
    with pytest.raises(ValueError, match="allowed: vec_env='native'"):
        build_vec_env(2, vec_env="supersuit", **EGO)
