"""Bad input: invalid config values and invalid actions get clear errors and change nothing."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mets.envs import METSConfig, mets_v1

BAD_CONFIGS = [
    ("grid_size", (2, 20), ">= 3"),
    ("grid_size", (20,), "pair"),
    ("grid_size", (20.5, 20), "integers"),
    ("n_uavs", 0, ">= 1"),
    ("n_uavs", 2.5, "integer"),
    ("base", (20, 0), "inside the grid"),
    ("base", (-1, 0), "inside the grid"),
    ("n_targets", -1, ">= 0"),
    ("n_obstacles", 400, "at most 396"),
    ("max_steps", 0, ">= 1"),
    ("detect_radius", -1.0, ">= 0"),
    ("obstacle_radius", -2, ">= 0"),
    ("obstacle_radius", 1.5, "integer"),
    ("target_alert_radius", -0.1, ">= 0"),
    ("escape_cells", -1, ">= 0"),
    ("escape_attempts", -1, ">= 0"),
    ("escape_move_prob", 1.5, "[0, 1]"),
    ("escape_detect_prob", -0.1, "[0, 1]"),
    ("sensor_p", 2.0, "[0, 1]"),
    ("prior", 0.995, "inside belief_clip"),
    ("p_max", 1.2, "[0, 1]"),
    ("belief_clip", (0.9, 0.1), "low < high"),
    ("belief_clip", (0.0, 1.5), "low < high"),
    ("confirm_threshold", -0.5, "[0, 1]"),
    ("d_safe", -1.0, ">= 0"),
    ("reward_weights", (1.0, 2.0), "three numbers"),
    ("r_first", "five", "a number"),
    ("gcla", "yes", "True or False"),
    ("ascent_rate", -0.5, ">= 0"),
    ("ascent_steps", -3, ">= 0"),
    ("obs_type", "image", "'flat' or 'dict'"),
    ("privileged_state", 1, "True or False"),
    ("cell_size_m", 0, "> 0"),
]


@pytest.mark.parametrize("key, value, allowed", BAD_CONFIGS)
def test_invalid_config_value_names_key_value_and_allowed(key, value, allowed):
    with pytest.raises(ValueError) as err:
        mets_v1.parallel_env(**{key: value})
    message = str(err.value)
    assert key in message and allowed in message
    if key != "n_obstacles":
        assert repr(tuple(value) if isinstance(value, list) else value) in message


def test_too_many_targets_and_obstacles():
    with pytest.raises(ValueError, match="n_targets \\+ n_obstacles"):
        METSConfig(grid_size=(4, 4), n_targets=7, n_obstacles=6)
    METSConfig(grid_size=(4, 4), n_targets=6, n_obstacles=6)  # 16 - 4 (the corner base's 2x2) = 12: fits
    with pytest.raises(ValueError, match="at most 7"):
        METSConfig(grid_size=(4, 4), base=(1, 1), n_targets=4, n_obstacles=4)  # 16 - 9


def test_unknown_config_key_lists_allowed():
    with pytest.raises(ValueError, match="Unknown METS config key.*grid_sise.*Allowed keys: grid_size"):
        mets_v1.parallel_env(grid_sise=(10, 10))


def test_config_round_trip_and_lists():
    cfg = METSConfig.from_kwargs(grid_size=[30, 30], gcla=True)
    assert cfg.grid_size == (30, 30)
    assert METSConfig.from_kwargs(**cfg.to_dict()) == cfg
    assert cfg.replace(n_uavs=4).n_uavs == 4


def _state(env):
    c = env.core
    return [
        a.copy()
        for a in (c.tepm.belief, c.uav_xy, c.targets.xy, c.targets.state, c.scanned, c.obstacles.known, c.t, c.tally.reward)
    ] + [c.draws.generators[0].bit_generator.state["state"]["state"]]


BAD_ACTIONS = [
    ({"uav_0": 9, "uav_1": 0, "uav_2": 0}, "action 9 is invalid; allowed: integers 0..8"),
    ({"uav_0": -1, "uav_1": 0, "uav_2": 0}, "action -1 is invalid"),
    ({"uav_0": 1.5, "uav_1": 0, "uav_2": 0}, "dtype float64 are invalid"),
    ({"uav_0": "up", "uav_1": 0, "uav_2": 0}, "are invalid"),
    ({"uav_0": [1, 2], "uav_1": 0, "uav_2": 0}, "invalid"),
    ({"uav_0": 1, "uav_1": 0}, "missing \\['uav_2'\\]"),
    ({"uav_0": 1, "uav_1": 0, "uav_2": 0, "uav_7": 3}, "unknown \\['uav_7'\\]"),
    ({"uav_0": None, "uav_1": 0, "uav_2": 0}, "invalid"),
]


@pytest.mark.parametrize("actions, message", BAD_ACTIONS)
def test_invalid_actions_raise_and_leave_state_unchanged(actions, message):
    env = mets_v1.parallel_env()
    env.reset(seed=3)
    env.step({a: 1 for a in env.agents})
    before = _state(env)
    with pytest.raises(ValueError, match=message):
        env.step(actions)
    after = _state(env)
    assert all(np.array_equal(x, y) for x, y in zip(before, after))
    env.step({a: 1 for a in env.agents})  # and it still works


def test_integer_valued_floats_and_numpy_ints_are_accepted():
    env = mets_v1.parallel_env()
    env.reset(seed=3)
    env.step({"uav_0": np.int64(2), "uav_1": 2.0, "uav_2": np.uint8(2)})
    assert (env.uav_cells == [1, 1]).all()


@pytest.mark.parametrize("kind", ["native", "supersuit"])
@pytest.mark.parametrize(
    "actions, message",
    [
        (np.full(6, 9), "action 9 is invalid; allowed: integers 0..8"),
        (np.full(6, -1), "action -1 is invalid"),
        (np.full(6, 1.5), "actions of dtype float64 are invalid"),
        (np.array(["a"] * 6), "actions of dtype <U1 are invalid"),
        (np.zeros(5, dtype=int), "actions of shape (5,) are invalid"),
    ],
)
def test_vec_envs_name_bad_actions(kind, actions, message):
    from sb3_mets.envs import build_vec_env

    venv = build_vec_env(2, seed=0, vec_env=kind)
    venv.reset()
    with pytest.raises(ValueError) as err:
        venv.step(actions)
    assert message in str(err.value)
