"""EGO-MAPPO's warm start (docs/algorithms.md, "EGO-MAPPO"): the planner's moves read from any METS VecEnv, DAgger
onto the actor, and the critic warm-up."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from sb3_mets import make_vec_env
from sb3_mets.heuristics.greedy_entropy import GreedyEntropy
from sb3_mets.mappo import EgoMAPPO
from sb3_mets.mappo.imitation import dagger, planner_actions

RANGES = {"n_uavs": [2, 4], "map_side": [15, 25]}


def test_the_planners_moves_on_an_ego_vecenv_are_the_planners_on_the_flat_one():
    """The simulation does not depend on the observation: seeded alike, the two VecEnvs fly the same episodes, and the
    moves read from the ego VecEnv's cores are the planner's on the flat observations."""
    ego, flat = make_vec_env(3, seed=4, obs_type="ego_dict"), make_vec_env(3, seed=4)
    planner = GreedyEntropy(flat)
    ego.reset()
    obs = flat.reset()
    for _ in range(60):  # past the 50-step episodes: the resets too
        moves = planner.predict(obs)[0]
        np.testing.assert_array_equal(planner_actions(ego), moves)
        ego.step(moves)
        obs, *_ = flat.step(moves)


def test_the_planners_moves_on_a_mixed_vecenv_cover_every_slot_and_keep_off_known_obstacles():
    venv = make_vec_env(6, seed=1, obs_type="ego_dict", scenario_ranges=RANGES)
    venv.reset()
    for _ in range(40):
        moves = planner_actions(venv)
        masks = venv.unwrapped.action_masks()
        assert moves.shape == (venv.num_envs,)
        assert masks[np.arange(venv.num_envs), moves].all()
        venv.step(moves)


def _agreement(model, venv, steps=30) -> float:
    """Share of visited slots where the actor's likeliest move is the planner's (the planner flying)."""
    venv.seed(99)
    obs = venv.reset()
    hits = []
    for _ in range(steps):
        moves = planner_actions(venv)
        masks = venv.unwrapped.action_masks()
        mine, _ = model.predict(obs, deterministic=True, action_masks=masks)
        hits.append(np.mean(mine == moves))
        obs, *_ = venv.step(moves)
    return float(np.mean(hits))


@pytest.fixture(scope="module")
def imitated():
    venv = make_vec_env(4, seed=2, obs_type="ego_dict", scenario_ranges=RANGES)
    model = EgoMAPPO("MAPPOPolicy", venv, seed=2, n_steps=10)
    before = _agreement(model, venv)
    log = dagger(model, venv, timesteps=6000, rounds=3, epochs=4, batch_size=256, seed=2)
    return model, venv, before, log


def test_dagger_fits_the_actor_to_the_planner(imitated):
    model, venv, before, log = imitated
    assert [r["round"] for r in log] == [0, 1, 2]
    assert log[0]["rows"] < log[1]["rows"] < log[2]["rows"]  # the rounds' data add up
    after = _agreement(model, venv)
    assert after > before + 0.2, (before, after)
    assert after > 0.5


def test_dagger_refuses_a_budget_below_a_step_a_round():
    venv = make_vec_env(2, seed=2, obs_type="ego_dict")
    model = EgoMAPPO("MAPPOPolicy", venv, seed=2, n_steps=10)
    with pytest.raises(ValueError, match=r"timesteps=5, rounds=2.*timesteps >= rounds x 6 slots"):
        dagger(model, venv, timesteps=5, rounds=2)


def test_the_warm_start_runs_once_and_is_saved_with_the_model(tmp_path):
    venv = make_vec_env(2, seed=3, obs_type="ego_dict", scenario_ranges=RANGES)
    rollout = 10 * venv.num_envs  # teams of 2 and 3 UAVs
    kwargs = {"n_steps": 10, "batch_size": rollout, "n_epochs": 1, "imitation_timesteps": 600, "imitation_rounds": 2}
    model = EgoMAPPO("MAPPOPolicy", venv, seed=3, **kwargs)
    model.learn(rollout)
    assert [r["round"] for r in model.imitation_log] == [0, 1]
    assert model.num_timesteps == rollout  # the budget counts PPO's agent-steps
    model.save(tmp_path / "m.zip")
    loaded = EgoMAPPO.load(tmp_path / "m.zip", env=venv, device="cpu")
    assert loaded.imitation_log == model.imitation_log
    weights = [p.detach().clone() for p in loaded.policy.actor_parameters]
    loaded.imitation_epochs = 0  # were it to imitate again, fitting would fail on 0 epochs
    loaded.learn(rollout, reset_num_timesteps=False)
    assert loaded.num_timesteps == 2 * rollout
    assert any(not th.equal(a, b) for a, b in zip(weights, loaded.policy.actor_parameters))


def test_the_critic_warm_up_leaves_the_actor_and_trains_the_critic():
    venv = make_vec_env(2, seed=5, obs_type="ego_dict")
    model = EgoMAPPO("MAPPOPolicy", venv, seed=5, n_steps=10, n_epochs=2, critic_warmup_rollouts=1)
    actor = [p.detach().clone() for p in model.policy.actor_parameters]
    critic = [p.detach().clone() for p in model.policy.critic_parameters]
    model.learn(60)  # one rollout of 10 steps x 6 slots
    assert all(th.equal(a, b) for a, b in zip(actor, model.policy.actor_parameters))
    assert any(not th.equal(a, b) for a, b in zip(critic, model.policy.critic_parameters))
    model.learn(60, reset_num_timesteps=False)  # the second rollout trains the actor
    assert any(not th.equal(a, b) for a, b in zip(actor, model.policy.actor_parameters))


def test_bad_warm_start_values_are_refused():
    venv = make_vec_env(2, seed=5, obs_type="ego_dict")
    with pytest.raises(ValueError, match=r"imitation_timesteps=-1 .* must be >= 0"):
        EgoMAPPO("MAPPOPolicy", venv, n_steps=10, imitation_timesteps=-1)
