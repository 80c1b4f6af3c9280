"""EGO-MAPPO's plan prior (docs/algorithms.md, "EGO-MAPPO"): α added to the logit of the team plan's move, read from
the observation, in training, in ``predict`` and in the ONNX actor."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from sb3_mets import make_vec_env
from sb3_mets.envs.ego import EgoLayout
from sb3_mets.mappo import EgoMAPPO
from sb3_mets.mappo.imitation import planned_moves, planner_actions
from sb3_mets.mappo.policies import add_plan_prior

RANGES = {"n_uavs": [2, 4], "map_side": [15, 25]}


def _model(prior: float, **kwargs) -> EgoMAPPO:
    venv = make_vec_env(3, seed=3, obs_type="ego_dict", ego_plan=True, scenario_ranges=RANGES)
    return EgoMAPPO("MAPPOPolicy", venv, seed=3, n_steps=10, policy_kwargs={"plan_prior": prior}, **kwargs)


def test_the_prior_adds_alpha_to_the_plans_move_only():
    logits = th.randn(5, 9)
    obs = th.zeros(5, 20)
    moves = th.tensor([0, 4, 8, 2, 2])
    obs[th.arange(5), 11 + moves] = 1.0
    out = add_plan_prior(logits, obs, 2.5, (11, 20))
    expected = logits.clone()
    expected[th.arange(5), moves] += 2.5
    assert th.equal(out, expected)


def test_with_its_own_logits_at_zero_the_actor_flies_the_plan():
    """The network's head at zero: the deterministic move is the plan's on every slot, drawn with probability
    e^α / (e^α + allowed moves − 1)."""
    model = _model(3.0)
    with th.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    venv = model.env
    obs = venv.reset()
    layout = EgoLayout.of(venv.mets_config)
    assert model.policy.plan_window == layout.plan_move_window()
    for _ in range(12):
        moves, masks = planner_actions(venv), venv.unwrapped.action_masks()
        mine, _ = model.predict(obs, deterministic=True, action_masks=masks)
        np.testing.assert_array_equal(mine, moves)
        x = th.as_tensor(obs["obs"])
        probs = model.policy.action_distribution(x, th.as_tensor(masks)).distribution.probs
        plan = planned_moves(x, layout)
        expected = np.e**3 / (np.e**3 + masks.sum(axis=1) - 1)
        np.testing.assert_allclose(probs[th.arange(len(plan)), plan].detach().numpy(), expected, rtol=1e-5)
        obs, *_ = venv.step(moves)


def test_without_the_prior_the_same_actor_does_not_fly_the_plan():
    model = _model(0.0)
    with th.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    obs = model.env.reset()
    mine, _ = model.predict(obs, deterministic=True)
    assert (mine == 0).all()  # equal logits: the first move


def test_the_prior_is_saved_and_the_onnx_actor_adds_it(tmp_path):
    pytest.importorskip("onnxruntime")
    from sb3_mets.deploy import OnnxActor
    from sb3_mets.runs.onnx_export import export_actor, sample_observations

    model = _model(2.0)
    model.learn(60)
    model.save(tmp_path / "m.zip")
    loaded = EgoMAPPO.load(tmp_path / "m.zip", device="cpu")
    assert loaded.policy.plan_prior == 2.0 and loaded.policy.plan_window == model.policy.plan_window
    env_kwargs = dict(loaded.env_config)
    onnx_path, _ = export_actor(loaded, str(tmp_path / "actor.onnx"), "ego_mappo", env_kwargs)
    obs = sample_observations(env_kwargs, 600, seed=4)
    actor = OnnxActor(onnx_path)
    assert np.array_equal(actor.predict(obs)[0], loaded.predict(obs, deterministic=True)[0])
    with th.no_grad():
        plain = loaded.policy.action_net(loaded.policy.actor_net(loaded.policy.actor_norm(th.as_tensor(obs))))
    assert not np.array_equal(actor.predict(obs)[0], plain.argmax(dim=1).numpy())  # the prior changes moves


def test_bad_priors_are_refused():
    with pytest.raises(ValueError, match=r"plan_prior=-1.0 is invalid; allowed: a float >= 0"):
        _model(-1.0)
    venv = make_vec_env(2, seed=2, obs_type="ego_dict")
    with pytest.raises(ValueError, match="plan_prior=2.0 reads the team plan's move.*allowed: an env with ego_plan=True"):
        EgoMAPPO("MAPPOPolicy", venv, policy_kwargs={"plan_prior": 2.0})
