"""Why a policy collides: each UAV-step in collision (Eq. 5, SPEC §2) sorted by what the UAV knew and did.

``python -m sb3_mets.evaluate ... --collisions`` prints it. A collision is *avoidable* when the UAV ends its move on
a cell it knew, when it chose the move, to be within ``d_safe`` of an obstacle (one the action masks forbid, or
"stay" on such a cell): its own observation showed the obstacle; *unavoidable* otherwise (an obstacle not yet
known). Each one is also counted by how it came:

- ``entered``: the UAV was safe before the step; ``stayed``: it was in collision already and kept there (the
  "stay" move, or a move clipped at the border); ``moved_on``: it was in collision and moved to another unsafe cell;
- ``on_obstacle``: the UAV's cell is an obstacle; ``beside``: it is within ``d_safe`` of one.

The PettingZoo env flies the episodes (episode i seeded ``seed + i``, as :func:`~sb3_mets.common.runs.fly`), and
:func:`fly_counting_collisions` gives the episodes' metrics from the same flight, so that an evaluation with the
breakdown flies each episode once.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

__all__ = ["collision_breakdown", "fly_counting_collisions", "BREAKDOWN_KEYS"]

#: the counts :func:`collision_breakdown` returns, in the order it prints them
BREAKDOWN_KEYS = ("collisions", "avoidable", "unavoidable", "entered", "stayed", "moved_on", "on_obstacle", "beside")


def collision_breakdown(
    policy: Any, env_kwargs: dict[str, Any], episodes: int, seed: int, deterministic: bool = True
) -> dict[str, float]:
    """The counts of :data:`BREAKDOWN_KEYS` per episode (their means over ``episodes`` episodes)."""
    return fly_counting_collisions(policy, env_kwargs, episodes, seed, deterministic)[1]


def fly_counting_collisions(
    policy: Any, env_kwargs: dict[str, Any], episodes: int, seed: int, deterministic: bool = True
) -> tuple[list[dict[str, float]], dict[str, float]]:
    """Each episode's metrics (those :func:`~sb3_mets.common.runs.fly` gives) and :func:`collision_breakdown`'s
    counts, from one flight of the PettingZoo env."""
    from sb3_mets.common.runs import pettingzoo_flight
    from sb3_mets.envs import mets_v1

    if episodes < 1:
        raise ValueError(f"episodes={episodes} is invalid; allowed: an integer >= 1.")
    env = mets_v1.parallel_env(**env_kwargs)
    counts: Counter = Counter()
    results = []
    for episode in range(episodes):
        seen = None  # before a step: the UAVs' cells, and the cells they know to be within d_safe of an obstacle
        for actions in pettingzoo_flight(policy, env, seed + episode, deterministic):
            obstacles = env.core.obstacles
            if seen is not None and actions is not None:
                _count(counts, obstacles, *seen, env.core.uav_cell[0])
            seen = (env.core.uav_cell[0].copy(), obstacles.known_unsafe[0].copy())
        results.append(env.core.metrics(0))  # the episode has ended: the metrics of its last step's infos
    env.close()
    return results, {key: counts[key] / episodes for key in BREAKDOWN_KEYS}


def _count(counts: Counter, obstacles, before: np.ndarray, known_unsafe: np.ndarray, after: np.ndarray) -> None:
    """Add one step's collisions (copy 0) to ``counts``: ``before``/``after`` the UAVs' cells, ``known_unsafe`` the
    cells the UAVs knew to be within ``d_safe`` of an obstacle when they chose their moves."""
    collide, true = obstacles.collide[0], obstacles.true[0]
    for u in np.flatnonzero(collide[after]):
        counts["collisions"] += 1
        counts["avoidable" if known_unsafe[after[u]] else "unavoidable"] += 1
        if not collide[before[u]]:
            counts["entered"] += 1
        else:
            counts["stayed" if after[u] == before[u] else "moved_on"] += 1
        counts["on_obstacle" if true[after[u]] else "beside"] += 1
