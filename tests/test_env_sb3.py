"""The SB3 bridge, both kinds (SuperSuit's with its seeding and truncation repaired, and the native one):
seeding, truncation, episode metrics; PPO runs on it."""

from __future__ import annotations

import csv
import os

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure

from sb3_mets.envs import METRIC_KEYS, build_vec_env, mets_v1
from sb3_mets.runs.training.callbacks import METSMetricsCallback

pytestmark = pytest.mark.parametrize("kind", ["supersuit", "native"])


def _ppo_parameters(kind, seed, **kwargs):
    venv = build_vec_env(2, seed=1, vec_env=kind, **kwargs)
    policy = "MultiInputPolicy" if kwargs.get("obs_type") == "dict" else "MlpPolicy"
    model = PPO(policy, venv, n_steps=64, batch_size=64, n_epochs=1, seed=seed)  # seed= calls venv.seed()
    model.learn(256)
    assert model.num_timesteps == 384  # whole rollouts of 64 steps x 6 slots
    assert len(model.ep_info_buffer) > 0 and "coverage_rate" in model.ep_info_buffer[0]
    return [p.detach().clone() for p in model.policy.parameters()]


@pytest.mark.parametrize("obs_type", ["flat", "dict"])
def test_ppo_with_a_seed_is_reproducible(kind, obs_type):
    # SuperSuit's SB3 wrapper has no seed(): PPO(..., seed=s) needs the repaired one, and the seed must reach
    # the env copies (the same seed: the same parameters to the bit; another: other parameters)
    a, b, c = (_ppo_parameters(kind, s, obs_type=obs_type) for s in (1, 1, 2))
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_dict_variant_carries_the_agent_specific_state(kind):
    venv = build_vec_env(2, seed=1, obs_type="dict", vec_env=kind)
    assert set(venv.observation_space.spaces) == {"obs", "state"}
    obs = venv.reset()
    for copy in range(2):
        ref = mets_v1.parallel_env(obs_type="dict")
        ref_obs, _ = ref.reset(seed=1 + copy)
        for k, agent in enumerate(ref.possible_agents):
            assert np.array_equal(obs["state"][3 * copy + k], ref_obs[agent]["state"])
            assert np.array_equal(obs["obs"][3 * copy + k], ref_obs[agent]["obs"])
    obs, *_ = venv.step(np.array([1, 7, 8, 1, 7, 8]))
    assert not np.array_equal(obs["state"][0], obs["state"][1])  # apart, "this UAV" differs between UAVs


def test_slots_are_copies_times_agents_in_order(kind):
    venv = build_vec_env(2, seed=10, vec_env=kind)
    obs = venv.reset()
    assert venv.num_envs == 6 and obs.shape == (6, 487)
    for copy in range(2):
        ref = mets_v1.parallel_env()
        ref_obs, _ = ref.reset(seed=10 + copy)
        for k, agent in enumerate(ref.possible_agents):
            assert np.array_equal(obs[3 * copy + k], ref_obs[agent])
    actions = np.array([1, 2, 7, 0, 8, 4])
    obs, rew, dones, infos = venv.step(actions)
    for copy in range(2):
        ref = mets_v1.parallel_env()
        ref.reset(seed=10 + copy)
        ref_obs, ref_rew, *_ = ref.step(dict(zip(ref.possible_agents, actions[3 * copy : 3 * copy + 3])))
        for k, agent in enumerate(ref.possible_agents):
            assert np.array_equal(obs[3 * copy + k], ref_obs[agent])
            assert rew[3 * copy + k] == pytest.approx(ref_rew[agent])


def _trace(seed, kind, steps=60):
    venv = build_vec_env(2, seed=seed, vec_env=kind)
    rng = np.random.default_rng(0)
    out = [venv.reset()]
    for _ in range(steps):
        obs, rew, _, _ = venv.step(rng.integers(0, 9, 6))
        out += [obs, rew]
    return out


def test_same_seed_same_trajectories_other_seed_different(kind):
    a, b, c = _trace(3, kind), _trace(3, kind), _trace(4, kind)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_reset_with_seed_argument(kind):
    venv = build_vec_env(1, vec_env=kind)
    first = venv.reset(seed=5)
    venv.step(np.zeros(3, dtype=int))
    assert np.array_equal(venv.reset(seed=5), first)


def test_time_limit_is_truncation_with_terminal_observation(tmp_path, kind):
    venv = build_vec_env(2, seed=0, max_steps=5, monitor_dir=str(tmp_path), vec_env=kind)
    venv.reset()
    for t in range(5):
        obs, rew, dones, infos = venv.step(np.full(6, 7))
        assert dones.all() == (t == 4)
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (487,)
        assert not np.allclose(info["terminal_observation"][:400], 0.5)  # the last state, scanned
        ep = info["episode"]
        assert ep["l"] == 5 and ep["r"] == pytest.approx(info["episode_reward"], rel=1e-5)
        assert set(METRIC_KEYS) <= set(ep)
    assert np.allclose(obs[:, :400], 0.5)  # auto-reset: the new episode's first observation
    venv.close()
    with open(os.path.join(tmp_path, "monitor.csv")) as f:
        lines = f.read().splitlines()
    assert lines[0].startswith("#")
    rows = list(csv.DictReader(lines[1:]))
    assert len(rows) == 2  # one row per env copy's episode, not one per UAV
    assert {"r", "l", "t", *METRIC_KEYS} <= set(rows[0])


def test_metrics_reach_sb3_logger(tmp_path, kind):
    venv = build_vec_env(1, seed=0, max_steps=10, vec_env=kind)
    model = PPO("MlpPolicy", venv, n_steps=40, batch_size=60, n_epochs=1, seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(240, callback=METSMetricsCallback(n_uavs=3))
    with open(os.path.join(tmp_path, "progress.csv")) as f:
        rows = list(csv.DictReader(f))
    last = rows[-1]
    assert float(last["rollout/ep_coverage_rate_mean"]) > 0
    assert int(last["time/env_steps"]) == model.num_timesteps // 3
    assert int(last["time/episodes"]) == model.num_timesteps // 3 // 10
    assert "rollout/ep_rew_mean" in last


def test_get_attr_and_bad_copies(kind):
    venv = build_vec_env(2, seed=0, gcla=True, vec_env=kind)
    assert venv.get_attr("config")[0].gcla and len(venv.get_attr("config")) == 6
    assert venv.mets_config.gcla
    with pytest.raises(ValueError, match="n_copies"):
        build_vec_env(0, vec_env=kind)
