"""The collision breakdown of ``evaluate --collisions``: every collision counted once in each split, the total
equal to the env's own metric, and avoidable only where the UAV knew the obstacle."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mets.runs.evaluation.collisions import collision_breakdown, fly_counting_collisions
from sb3_mets.runs.evaluation.flights import fly
from sb3_mets.runs.evaluation.policies import load_policy


@pytest.mark.parametrize("env_kwargs", [{}, {"obstacle_radius": 0}])
def test_each_split_adds_up_to_the_envs_collisions(env_kwargs):
    policy, kwargs = load_policy("lawnmower", None, env_kwargs)
    counts = collision_breakdown(policy, kwargs, 2, seed=1000)
    metric = sum(r["collisions"] for r in fly(policy, kwargs, 2, 1000)) / 2
    assert counts["collisions"] == pytest.approx(metric) and metric > 0  # the lawnmower ignores obstacles
    total = counts["collisions"]
    assert counts["avoidable"] + counts["unavoidable"] == pytest.approx(total)
    assert counts["entered"] + counts["stayed"] + counts["moved_on"] == pytest.approx(total)
    assert counts["on_obstacle"] + counts["beside"] == pytest.approx(total)
    if env_kwargs.get("obstacle_radius") == 0:  # a UAV learns of an obstacle only on it: some it cannot avoid
        assert counts["unavoidable"] > 0
    else:  # the LSFV window (radius 4) shows every obstacle within d_safe of the next cell
        assert counts["unavoidable"] == 0


def test_a_policy_that_keeps_the_masks_never_collides():
    policy, kwargs = load_policy("greedy_entropy", None, {})
    counts = collision_breakdown(policy, kwargs, 1, seed=1000)
    assert counts["collisions"] == 0


@pytest.mark.parametrize("algo", ["lawnmower", "greedy_entropy"])
def test_the_breakdowns_flight_gives_the_vecenvs_metrics(algo):
    """``evaluate --collisions`` reads the metrics from the breakdown's PettingZoo flight: episode for episode, they
    are those of the batched VecEnv's (the same seeds, the same deterministic moves)."""
    policy, kwargs = load_policy(algo, None, {})
    results, counts = fly_counting_collisions(policy, kwargs, 3, seed=1000)
    assert results == fly(policy, kwargs, 3, 1000)
    assert counts["collisions"] == pytest.approx(sum(r["collisions"] for r in results) / 3)


def test_bad_episodes():
    policy, kwargs = load_policy("lawnmower", None, {})
    with pytest.raises(ValueError, match="episodes=0 is invalid"):
        collision_breakdown(policy, kwargs, 0, seed=0)


@pytest.mark.parametrize("algo, policy", [("mappo", "MAPPOPolicy"), ("ippo", "MlpPolicy")])
def test_a_learners_breakdown_says_how_sure_it_was(algo, policy):
    """An untrained actor is close to uniform: the move taken at an avoidable collision had about 1/9, and the mass
    on the masked moves is about their share, counted here from the env's masks before each step."""
    from sb3_mets.algos import ALGO_ENV_KWARGS, ALGOS
    from sb3_mets.envs import mets_v1
    from sb3_mets.envs.vec_env import build_vec_env
    from sb3_mets.runs.evaluation.flights import pettingzoo_flight

    kwargs = {**ALGO_ENV_KWARGS[algo], "agent_id": algo == "ippo"}
    model = ALGOS[algo](policy, build_vec_env(1, seed=0, **kwargs), seed=0, n_steps=50, batch_size=50)
    _, counts = fly_counting_collisions(model, kwargs, 2, seed=1000)
    assert counts["avoidable"] > 0 and counts["move_prob"] == pytest.approx(1 / 9, abs=0.02)
    env, shares = mets_v1.parallel_env(**kwargs), []
    for episode in range(2):
        masks = None
        for step in pettingzoo_flight(model, env, 1000 + episode):
            if step is not None:
                shares += list((~masks).sum(axis=1) / 9)
            masks = env.action_masks()
    assert counts["unsafe_mass"] == pytest.approx(np.mean(shares), abs=0.01) and counts["unsafe_mass"] > 0


def test_a_planner_has_no_move_probabilities():
    policy, kwargs = load_policy("greedy_entropy", None, {})
    _, counts = fly_counting_collisions(policy, kwargs, 1, seed=1000)
    assert "move_prob" not in counts and "unsafe_mass" not in counts
