"""The UAVs' shares of the reward, ``reward_split`` "own" (docs/environment.md, "Reward and metrics")."""

from __future__ import annotations

import numpy as np
import pytest
from handmade import act, crafted

from sb3_mets import make_vec_env
from sb3_mets.envs.belief import entropy
from sb3_mets.envs.config import METSConfig
from sb3_mets.envs.core import METSCore
from sb3_mets.envs.joint_env import METSJointEnv

STAY = 8


def H(b: float) -> float:
    return float(entropy(np.array([b]))[0])


@pytest.mark.parametrize(
    "values",
    [{}, {"gcla": True}, {"n_uavs": 6, "grid_size": (15, 15), "n_targets": 6, "n_obstacles": 8}],
    ids=["default", "gcla", "six-uavs"],
)
def test_shares_sum_to_the_team_reward_and_leave_the_episode_unchanged(values):
    shared, own = (METSCore(METSConfig(reward_split=s, **values), 3) for s in ("shared", "own"))
    for core in (shared, own):
        core.seed([4, 5, 6])
        core.reset()
    rng = np.random.default_rng(0)
    apart = 0.0
    for _ in range(50):
        actions = rng.integers(0, 9, size=(3, shared.n_uavs))
        team, _ = shared.step(actions)
        reward, _ = own.step(actions)
        np.testing.assert_allclose(reward, team)
        np.testing.assert_allclose(shared.uav_rewards(team), np.repeat(team[:, None], shared.n_uavs, axis=1))
        shares = own.uav_rewards(reward)
        np.testing.assert_allclose(shares.sum(axis=1), reward, atol=1e-9)
        apart += np.abs(shares - shares.mean(axis=1, keepdims=True)).sum()
    assert own.metrics(0) == shared.metrics(0)
    assert apart > 1.0  # the UAVs' shares differ


@pytest.mark.parametrize("w", [0.5, 1.0])
def test_team_share_blends_each_share_with_the_teams_mean(w):
    own, blend = (METSCore(METSConfig(reward_split="own", team_share=v), 2) for v in (0.0, w))
    for core in (own, blend):
        core.seed([7, 8])
        core.reset()
    rng = np.random.default_rng(2)
    for _ in range(30):
        actions = rng.integers(0, 9, size=(2, own.n_uavs))
        reward, _ = own.step(actions)
        reward_blend, _ = blend.step(actions)
        np.testing.assert_allclose(reward_blend, reward)
        expected = (1 - w) * own.uav_rewards(reward) + w * reward[:, None] / own.n_uavs
        np.testing.assert_allclose(blend.uav_rewards(reward_blend), expected, atol=1e-12)
        np.testing.assert_allclose(blend.uav_rewards(reward_blend).sum(axis=1), reward, atol=1e-9)


def test_team_share_is_refused_outside_its_range_and_without_own_shares():
    with pytest.raises(ValueError, match=r"team_share=1\.5 is invalid; allowed: a number in \[0, 1\]"):
        METSConfig(reward_split="own", team_share=1.5)
    with pytest.raises(ValueError, match="team_share=0.5 .* reward_split='shared'; allowed: team_share=0, or"):
        METSConfig(team_share=0.5)


def test_a_cell_scanned_by_two_uavs_is_split_and_so_is_the_search_there():
    # the discs of (5, 5) and (9, 5) meet in one cell, (7, 5), where the target stands: both scans report it
    env, _ = crafted(uavs=[(5, 5), (9, 5), (15, 15)], targets=[(7, 5)], escape_move_prob=0.0, reward_split="own")
    _, rewards, _, _, _ = act(env, STAY, STAY, STAY)
    lost = H(0.5) - H(0.1)
    shared_cell = (H(0.5) - H(0.81 / 0.82)) / 2  # 0.5 -> 0.9 -> 0.988 (Eq. 2 twice), split two ways
    assert rewards["uav_2"] == pytest.approx(0.2 * 13 * lost)
    for uav in ("uav_0", "uav_1"):
        assert rewards[uav] == pytest.approx(0.2 * (12 * lost + shared_cell) + 5.0 / 2)
    assert env.metrics()["first_searches"] == 1
    assert sum(rewards.values()) == pytest.approx(env.core.tally.reward[0])


def test_the_search_goes_to_the_uavs_whose_disc_holds_the_target():
    env, draws = crafted(uavs=[(5, 5), (15, 15)], targets=[(6, 5)], escape_move_prob=0.0, reward_split="own")
    _, rewards, _, _, _ = act(env, STAY, STAY)
    looked = 0.2 * 13 * (H(0.5) - H(0.1))  # H(0.9) = H(0.1): the target's cell loses as much as an empty one
    assert rewards["uav_1"] == pytest.approx(looked)
    assert rewards["uav_0"] == pytest.approx(looked + 5.0)


def test_a_collision_costs_its_own_uav():
    env, _ = crafted(uavs=[(5, 5), (15, 15)], obstacles=[(6, 5)], reward_split="own")
    _, rewards, _, _, _ = act(env, STAY, STAY)
    assert rewards["uav_0"] == pytest.approx(0.2 * 13 * (H(0.5) - H(0.1)) - 1.0)
    assert rewards["uav_1"] == pytest.approx(0.2 * 13 * (H(0.5) - H(0.1)))


@pytest.mark.parametrize("values", [{}, {"obs_type": "ego_dict", "scenario_ranges": {"n_uavs": [2, 4]}}])
def test_vec_env_slots_get_the_shares_and_the_monitor_the_team_return(values):
    venv = make_vec_env(3, seed=1, reward_split="own", **values)
    venv.reset()
    rng = np.random.default_rng(1)
    starts = venv.team_starts if hasattr(venv, "team_starts") else np.arange(0, venv.num_envs, 3)
    episodes, apart = [], 0.0
    while len(episodes) < 3:
        obs, rewards, dones, infos = venv.step(rng.integers(0, 9, size=venv.num_envs))
        apart += np.abs(rewards[starts] - rewards[starts + 1]).sum()  # the UAVs' shares, not one team reward each
        for s in np.flatnonzero(dones):
            if s in starts:
                episodes.append((infos[s]["episode"]["r"], infos[s]["episode_reward"]))
    for r, team in episodes:
        assert r == pytest.approx(team, abs=1e-6)
    assert apart > 1.0
    venv.close()


def test_the_joint_env_and_the_joint_learners_refuse_the_shares():
    with pytest.raises(ValueError, match="reward_split='own' is invalid; allowed: 'shared'"):
        METSJointEnv(reward_split="own")
    with pytest.raises(ValueError, match="reward_split"):
        make_vec_env(2, algo="qmix", reward_split="own")
    with pytest.raises(ValueError, match="reward_split='mine' is invalid; allowed: 'shared' or 'own'"):
        METSConfig(reward_split="mine")


def test_a_team_critic_refuses_the_shares():
    from sb3_mets.mappo import MAPPO

    with pytest.raises(ValueError, match="reward_split='own' gives each UAV its own reward.*team_critic"):
        MAPPO("MAPPOPolicy", make_vec_env(1, algo="mappo", reward_split="own"), n_steps=10, batch_size=30)


@pytest.mark.parametrize("split", ["shared", "own"])
def test_ego_mappo_learns_from_each_uavs_share(split):
    from sb3_mets.mappo import EgoMAPPO

    venv = make_vec_env(2, algo="ego_mappo", seed=3, ego_agent_state=True, reward_split=split)
    model = EgoMAPPO("MAPPOPolicy", venv, seed=3, n_steps=10, batch_size=30)
    model.learn(10 * venv.num_envs)
    rewards = model.rollout_buffer.rewards  # (steps, slots)
    bounds = np.append(venv.team_starts, venv.num_envs)
    spread = max(np.ptp(rewards[:, a:b], axis=1).max() for a, b in zip(bounds[:-1], bounds[1:]))
    assert spread > 0.01 if split == "own" else spread == 0.0
