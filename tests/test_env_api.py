"""PettingZoo / Gymnasium API: factories, seeding, episodes, ids, rendering (PettingZoo's own conformance
tests: test_pettingzoo_conformance.py)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import sb3_mets  # noqa: F401  (registers METS-v1)
from sb3_mets.envs import ENV_IDS, METRIC_KEYS, make, mets_v1


def test_metadata_and_factories():
    """PettingZoo's three factories: ``parallel_env`` the env, ``raw_env`` its unwrapped AEC form, ``env`` that form
    with PettingZoo's checks."""
    from pettingzoo import AECEnv, ParallelEnv
    from pettingzoo.utils.wrappers import BaseWrapper, OrderEnforcingWrapper

    env = mets_v1.parallel_env()
    assert isinstance(env, ParallelEnv) and isinstance(env, mets_v1.METSParallelEnv)
    raw = mets_v1.raw_env()
    assert isinstance(raw, AECEnv) and not isinstance(raw, BaseWrapper)
    assert isinstance(mets_v1.env(), OrderEnforcingWrapper) and mets_v1.env().unwrapped.metadata == raw.metadata
    with pytest.raises(AssertionError):  # AssertOutOfBoundsWrapper: a move outside the 9 is refused
        wrapped = mets_v1.env()
        wrapped.reset(seed=0)
        wrapped.step(9)
    assert env.metadata["name"] == "mets_v1"
    assert set(env.metadata["render_modes"]) == {"human", "rgb_array"}
    assert env.possible_agents == ["uav_0", "uav_1", "uav_2"]
    assert env.observation_space("uav_0") is env.observation_space("uav_1")
    assert env.action_space("uav_0").n == 9


def _rollout(env, seed, steps=120):
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=seed)
    trace = [np.stack(list(obs.values()))]
    for _ in range(steps):
        if not env.agents:
            obs, _ = env.reset()
        a = rng.integers(0, 9, len(env.agents))
        obs, rew, *_ = env.step(dict(zip(env.agents, a)))
        trace.append(np.stack(list(obs.values())))
        trace.append(np.array(list(rew.values())))
    return trace


def test_same_seed_same_trajectory_other_seed_different():
    a = _rollout(mets_v1.parallel_env(), 7)
    b = _rollout(mets_v1.parallel_env(), 7)
    c = _rollout(mets_v1.parallel_env(), 8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_episode_truncates_at_max_steps_with_metrics():
    env = mets_v1.parallel_env(max_steps=7)
    env.reset(seed=0)
    for t in range(7):
        obs, rew, term, trunc, infos = env.step({a: 8 for a in env.agents})
        assert not any(term.values())
        assert all(trunc.values()) == (t == 6)
    assert env.agents == []
    info = infos["uav_0"]
    assert set(METRIC_KEYS) <= set(info)
    assert info["length"] == 7
    assert info["coverage_rate"] == pytest.approx(env.scanned_mask.mean())
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"uav_0": 0})


def test_ids_pettingzoo_and_gymnasium():
    assert "METS-v1" in ENV_IDS
    env = make("METS-v1", gcla=True)
    assert env.config.gcla
    with pytest.raises(ValueError, match="METS-v1"):
        make("METS-v9")
    genv = gymnasium.make("METS-v1", n_uavs=2)
    obs, _ = genv.reset(seed=3)
    assert obs.shape == (2, 400 + 81 + 4)
    from gymnasium.utils.env_checker import check_env

    check_env(genv.unwrapped, skip_render_check=True)
    obs, r, term, trunc, info = genv.step(genv.action_space.sample())
    assert isinstance(r, float) and not term


def test_render_rgb_array():
    env = mets_v1.parallel_env(render_mode="rgb_array", gcla=True)
    env.reset(seed=2)
    for _ in range(12):
        env.step({a: np.random.randint(9) for a in env.agents})
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    assert img.shape[0] > 200 and img.shape[1] > 200
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 10  # a real picture, not a blank canvas
    img2 = env.render()
    assert np.array_equal(img, img2)
    env.close()


def test_render_human_and_none(monkeypatch):
    import matplotlib.pyplot as plt

    monkeypatch.setattr(plt, "pause", lambda *_: None)
    env = mets_v1.parallel_env(render_mode="human")
    env.reset(seed=0)
    env.step({a: 1 for a in env.agents})
    assert env.render() is None  # shown in the window, not returned
    env.close()
    with pytest.warns(UserWarning, match="render_mode"):
        assert mets_v1.parallel_env().render() is None
    with pytest.raises(ValueError, match="render_mode"):
        mets_v1.parallel_env(render_mode="ascii")


def test_views_are_read_only(default_env):
    for view in (
        default_env.belief_map,
        default_env.uav_cells,
        default_env.target_cells,
        default_env.target_states,
        default_env.known_obstacles,
        default_env.true_obstacles,
        default_env.scanned_mask,
    ):
        with pytest.raises(ValueError):
            view.flat[0] = 0
    assert default_env.step_count == 0


def test_env_survives_pickling():
    import pickle

    env = mets_v1.parallel_env()
    env.reset(seed=5)
    env.step({a: 2 for a in env.agents})
    clone = pickle.loads(pickle.dumps(env))
    for e in (env, clone):
        e.step({a: 2 for a in e.agents})
    assert np.array_equal(env.belief_map, clone.belief_map)
    assert clone.scanned_mask.any() and clone.metrics() == env.metrics()
