"""The collision breakdown of ``evaluate --collisions``: every collision counted once in each split, the total
equal to the env's own metric, and avoidable only where the UAV knew the obstacle."""

from __future__ import annotations

import pytest

from sb3_mets.common.collisions import collision_breakdown, fly_counting_collisions
from sb3_mets.common.runs import fly, load_policy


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
