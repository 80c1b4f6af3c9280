"""Why a policy collides: each UAV-step in collision (Eq. 5; docs/environment.md, "One step") sorted by what the
UAV knew and did.

``python -m sb3_mets.evaluate ... --collisions`` prints it. A collision is *avoidable* when the UAV ends its move on
a cell it knew, when it chose the move, to be within ``d_safe`` of an obstacle (one the action masks forbid, or
"stay" on such a cell): its own observation showed the obstacle; *unavoidable* otherwise (an obstacle not yet
known). Each one is also counted by how it came:

- ``entered``: the UAV was safe before the step; ``stayed``: it was in collision already and kept there (the
  "stay" move, or a move clipped at the border); ``moved_on``: it was in collision and moved to another unsafe cell;
- ``on_obstacle``: the UAV's cell is an obstacle; ``beside``: it is within ``d_safe`` of one.

For a learner whose moves come from a distribution that its observation alone gives (the MAPPO family, ``ippo``,
``ippo_masked``), it also tells how sure the policy was (:data:`CONFIDENCE_KEYS`): ``move_prob``, the mean
probability π(a|o) of the move taken at an avoidable collision (near 1/9 for a near-tie, near 1 for a move the
policy prefers), and ``unsafe_mass``, the mean over all UAV-steps of the probability on the moves the action masks
forbid (both before any masking of the policy's own).

The PettingZoo env flies the episodes (episode i seeded ``seed + i``, as :func:`~sb3_mets.runs.evaluation.flights.fly`), and
:func:`fly_counting_collisions` gives the episodes' metrics from the same flight, so that an evaluation with the
breakdown flies each episode once.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

__all__ = [
    "collision_breakdown",
    "fly_counting_collisions",
    "move_probabilities",
    "breakdown_lines",
    "BREAKDOWN_KEYS",
    "CONFIDENCE_KEYS",
]

#: the counts :func:`collision_breakdown` returns, in the order it prints them
BREAKDOWN_KEYS = ("collisions", "avoidable", "unavoidable", "entered", "stayed", "moved_on", "on_obstacle", "beside")
#: what it adds for a policy with move probabilities (:func:`move_probabilities`)
CONFIDENCE_KEYS = ("move_prob", "unsafe_mass")


def collision_breakdown(
    policy: Any, env_kwargs: dict[str, Any], episodes: int, seed: int, deterministic: bool = True
) -> dict[str, float]:
    """The counts of :data:`BREAKDOWN_KEYS` per episode (their means over ``episodes`` episodes), and
    :data:`CONFIDENCE_KEYS` where the policy has move probabilities (``move_prob`` only if it had an avoidable
    collision)."""
    return fly_counting_collisions(policy, env_kwargs, episodes, seed, deterministic)[1]


def fly_counting_collisions(
    policy: Any, env_kwargs: dict[str, Any], episodes: int, seed: int, deterministic: bool = True
) -> tuple[list[dict[str, float]], dict[str, float]]:
    """Each episode's metrics (those :func:`~sb3_mets.runs.evaluation.flights.fly` gives) and :func:`collision_breakdown`'s
    counts, from one flight of the PettingZoo env."""
    from sb3_mets.envs import mets_v1
    from sb3_mets.runs.evaluation.flights import pettingzoo_flight

    if episodes < 1:
        raise ValueError(f"episodes={episodes} is invalid; allowed: an integer >= 1.")
    env = mets_v1.parallel_env(**env_kwargs)
    counts: Counter = Counter()
    move_probs: list[float] = []  # π(a|o) of each avoidable collision's move
    unsafe_mass: list[float] = []  # per UAV-step, π's mass on the moves the masks forbid
    results = []
    for episode in range(episodes):
        seen = None  # before a step: the UAVs' cells, the cells they know to be within d_safe of an obstacle, masks
        for step in pettingzoo_flight(policy, env, seed + episode, deterministic):
            obstacles = env.core.obstacles
            if seen is not None and step is not None:
                actions, observation = step
                avoidable = _count(counts, obstacles, *seen[:2], env.core.uav_cell[0])
                probs = move_probabilities(policy, observation)
                if probs is not None:
                    unsafe_mass += (probs * ~seen[2]).sum(axis=1).tolist()
                    move_probs += [float(probs[u, actions[u]]) for u in avoidable]
            seen = (env.core.uav_cell[0].copy(), obstacles.known_unsafe[0].copy(), env.action_masks())
        results.append(env.core.metrics(0))  # the episode has ended: the metrics of its last step's infos
    env.close()
    breakdown = {key: counts[key] / episodes for key in BREAKDOWN_KEYS}
    if move_probs:
        breakdown["move_prob"] = float(np.mean(move_probs))
    if unsafe_mass:
        breakdown["unsafe_mass"] = float(np.mean(unsafe_mass))
    return results, breakdown


def move_probabilities(policy: Any, observation: Any) -> np.ndarray | None:
    """π(·|o_i) of each UAV, (n_uavs, n_moves), for a learner whose moves come from a distribution that its
    observation alone gives (MAPPO's policies, SB3's and MaskablePPO's, unmasked); None for the others (the
    planners, the Q-learners' arg max, a recurrent actor, whose distribution also depends on its state)."""
    import torch as th

    from sb3_mets.common.learners.policies import obs_part

    inner = getattr(policy, "policy", None)
    with th.no_grad():
        if hasattr(inner, "action_distribution"):  # MAPPOPolicy: the actor on the flat observation
            obs = th.as_tensor(np.asarray(obs_part(observation), dtype=np.float32), device=inner.device)
            distribution = inner.action_distribution(obs)
        elif hasattr(inner, "get_distribution") and not hasattr(inner, "lstm_actor"):  # SB3's ActorCriticPolicy
            obs, _ = inner.obs_to_tensor(observation)
            distribution = inner.get_distribution(obs)
        else:
            return None
        return distribution.distribution.probs.cpu().numpy()


def _count(counts: Counter, obstacles, before: np.ndarray, known_unsafe: np.ndarray, after: np.ndarray) -> list[int]:
    """Add one step's collisions (copy 0) to ``counts``: ``before``/``after`` the UAVs' cells, ``known_unsafe`` the
    cells the UAVs knew to be within ``d_safe`` of an obstacle when they chose their moves. Returns the UAVs whose
    collisions were avoidable."""
    collide, true = obstacles.collide[0], obstacles.true[0]
    avoidable = []
    for u in np.flatnonzero(collide[after]):
        counts["collisions"] += 1
        counts["avoidable" if known_unsafe[after[u]] else "unavoidable"] += 1
        if known_unsafe[after[u]]:
            avoidable.append(int(u))
        if not collide[before[u]]:
            counts["entered"] += 1
        else:
            counts["stayed" if after[u] == before[u] else "moved_on"] += 1
        counts["on_obstacle" if true[after[u]] else "beside"] += 1
    return avoidable


def breakdown_lines(breakdown: dict[str, float]) -> list[str]:
    """Printable lines of a :func:`fly_counting_collisions` breakdown (``evaluate --collisions``)."""
    lines = ["collisions per episode, by kind: " + ", ".join(f"{k} {breakdown[k]:.2f}" for k in BREAKDOWN_KEYS)]
    if any(k in breakdown for k in CONFIDENCE_KEYS):
        lines.append(
            "the policy's move probabilities: "
            + ", ".join(f"{k} {breakdown[k]:.3f}" for k in CONFIDENCE_KEYS if k in breakdown)
            + " (move_prob: of the move taken at an avoidable collision; unsafe_mass: on the moves the masks "
            "forbid, per UAV-step)"
        )
    return lines
