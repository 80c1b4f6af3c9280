"""EGO-MAPPO's warm start (docs/algorithms.md, "EGO-MAPPO"): the planner's moves read from any METS VecEnv, DAgger
onto the actor, and the critic warm-up."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.utils import update_learning_rate

from sb3_mets import make_vec_env
from sb3_mets.envs.ego import EgoLayout
from sb3_mets.heuristics.greedy_entropy import GreedyEntropy
from sb3_mets.mappo import EgoMAPPO
from sb3_mets.mappo.imitation import dagger, planned_moves, planner_actions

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


def _planned_probability(smoothing: float) -> tuple[float, float]:
    """The imitating actor's mean probability of the planner's move, and its largest of a masked move, after
    DAgger with ``smoothing`` on an ego VecEnv with the team plan."""
    venv = make_vec_env(4, seed=3, obs_type="ego_dict", ego_plan=True, scenario_ranges=RANGES)
    model = EgoMAPPO("MAPPOPolicy", venv, seed=3, n_steps=10)
    update_learning_rate(model.policy.actor_optimizer, 1e-3)
    dagger(model, venv, timesteps=8000, rounds=1, epochs=10, batch_size=256, seed=3, smoothing=smoothing)
    obs = venv.reset()
    planned, masked = [], []
    for _ in range(20):
        masks = venv.unwrapped.action_masks()
        moves = planner_actions(venv)
        with th.no_grad():
            p = th.softmax(model.policy.action_logits(th.as_tensor(obs["obs"]), th.as_tensor(masks)), dim=1).numpy()
        planned.append(p[np.arange(len(p)), moves])
        masked.append(p[~masks])
        obs, *_ = venv.step(moves)
    return float(np.concatenate(planned).mean()), float(np.concatenate(masked).max(initial=0.0))


def test_smoothing_keeps_the_actor_from_certainty_and_off_masked_moves():
    """With the team plan in the observation the planner's move is easy to copy: unsmoothed, the copy grows
    certain; smoothed, it keeps about the smoothing's share for the other allowed moves and none for the masked."""
    sharp, _ = _planned_probability(0.0)
    smooth, masked = _planned_probability(0.3)
    assert sharp > 0.85, sharp
    assert smooth < sharp - 0.1 and smooth < 0.8, (sharp, smooth)
    assert masked < 1e-6


def test_dagger_refuses_a_budget_below_a_step_a_round():
    venv = make_vec_env(2, seed=2, obs_type="ego_dict")
    model = EgoMAPPO("MAPPOPolicy", venv, seed=2, n_steps=10)
    with pytest.raises(ValueError, match=r"timesteps=5, rounds=2.*timesteps >= rounds x 6 slots"):
        dagger(model, venv, timesteps=5, rounds=2)
    with pytest.raises(ValueError, match=r"smoothing=1.0 are invalid.*0 <= smoothing < 1"):
        dagger(model, venv, timesteps=600, rounds=1, smoothing=1.0)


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


def test_the_planned_moves_read_from_the_observation_are_the_planners():
    venv = make_vec_env(3, seed=5, obs_type="ego_dict", ego_plan=True, scenario_ranges=RANGES)
    layout = EgoLayout.of(venv.mets_config)
    obs = venv.reset()
    for _ in range(8):
        moves = planner_actions(venv)
        np.testing.assert_array_equal(planned_moves(th.as_tensor(obs["obs"]), layout).numpy(), moves)
        obs, *_ = venv.step(moves)


def _ppo_agreement(imitation_coef: float) -> float:
    venv = make_vec_env(4, seed=6, obs_type="ego_dict", ego_plan=True, scenario_ranges=RANGES)
    model = EgoMAPPO(
        "MAPPOPolicy", venv, seed=6, n_steps=20, batch_size=40, n_epochs=5, learning_rate=1e-3, imitation_coef=imitation_coef
    )
    model.learn(10 * 20 * venv.num_envs)
    return _agreement(model, venv)


def test_the_imitation_term_keeps_ppo_near_the_plan():
    """Without a warm start, PPO with a strong imitation term learns the plan's moves; PPO alone does not."""
    alone, kept = _ppo_agreement(0.0), _ppo_agreement(5.0)
    assert kept > alone + 0.3 and kept > 0.6, (alone, kept)


def test_the_imitation_term_needs_the_plan_in_the_observation():
    venv = make_vec_env(2, seed=2, obs_type="ego_dict")
    with pytest.raises(ValueError, match="imitation_coef=0.5 reads the team plan.*allowed: ego_plan=True"):
        EgoMAPPO("MAPPOPolicy", venv, imitation_coef=0.5)
    with pytest.raises(ValueError, match="imitation_coef=-1.0 is invalid; allowed: >= 0"):
        EgoMAPPO("MAPPOPolicy", venv, imitation_coef=-1)
