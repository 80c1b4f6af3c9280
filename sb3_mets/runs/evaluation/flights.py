"""Fly a policy (a model or a planner) on METS-v1: team episodes on the batched VecEnv, one PettingZoo episode
step by step, one episode drawn."""

from __future__ import annotations

import inspect
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_mets.envs import METSConfig, mets_v1
from sb3_mets.envs.core import METRIC_KEYS
from sb3_mets.envs.vec_env import build_vec_env

__all__ = ["wants_action_masks", "evaluate_team", "fly", "pettingzoo_flight", "record_flight", "MAX_COPIES"]

#: env copies flown at once by :func:`fly` (more episodes go in batches of this many)
MAX_COPIES = 64


def wants_action_masks(policy: Any) -> bool:
    """Whether ``policy.predict`` takes the env's action masks (``action_masks=``): sb3-contrib's MaskablePPO, or a
    MAPPO variant with ``mask_known_obstacles``."""
    flag = getattr(policy, "mask_known_obstacles", None)
    if flag is not None:
        return bool(flag)
    try:
        return "action_masks" in inspect.signature(policy.predict).parameters
    except (TypeError, ValueError):
        return False


def evaluate_team(
    model: Any,
    venv: Any,
    n_episodes: int,
    n_agents: int,
    deterministic: bool = True,
    seed: int | None = None,
    one_per_copy: bool = False,
) -> list[dict[str, float]]:
    """Run ``model.predict`` on ``venv`` until ``n_episodes`` team episodes have ended.

    :param model: anything with SB3's ``predict(obs, state, episode_start, deterministic)``
    :param venv: a METS VecEnv (``build_vec_env``) whose slots come in teams of ``n_agents``
    :param n_episodes: team episodes to collect (the first to end, copies in index order at each step)
    :param n_agents: UAVs per env copy
    :param deterministic: deterministic actions
    :param seed: reseed the env before starting (copy i gets ``seed + i``), for a reproducible evaluation
    :param one_per_copy: collect the first episode of each of the first ``n_episodes`` copies, in copy order
        (with ``seed``: episode i is seeded ``seed + i``)
    :return: the episodes' metrics
    """
    n_copies = venv.num_envs // n_agents
    if n_episodes < 1 or (one_per_copy and n_episodes > n_copies):
        allowed = f"1..{n_copies} (one per env copy)" if one_per_copy else "an integer >= 1"
        raise ValueError(f"n_episodes={n_episodes} is invalid; allowed: {allowed}.")
    if seed is not None:
        venv.seed(seed)
    obs = venv.reset()
    state, starts = None, np.ones(venv.num_envs, dtype=bool)
    ended: dict[int, dict[str, float]] = {}  # order of ending -> metrics, or copy -> metrics (one_per_copy)
    masked = wants_action_masks(model)
    if masked:  # sb3-contrib's reading of a VecEnv's masks (env_method("action_masks")), as MaskablePPO's
        from sb3_contrib.common.maskable.utils import get_action_masks
    while len(ended) < n_episodes:
        masks = {"action_masks": get_action_masks(venv)} if masked else {}
        actions, state = model.predict(obs, state=state, episode_start=starts, deterministic=deterministic, **masks)
        obs, _, dones, infos = venv.step(actions)
        starts = dones
        for c in np.flatnonzero(np.asarray(dones)[::n_agents]):
            key = int(c) if one_per_copy else len(ended)
            if len(ended) < n_episodes and key < n_episodes and key not in ended:
                ended[key] = {k: infos[c * n_agents][k] for k in METRIC_KEYS}
    return [ended[k] for k in sorted(ended)]


def fly(
    policy: Any, env_kwargs: dict[str, Any], episodes: int, seed: int, deterministic: bool = True
) -> list[dict[str, float]]:
    """The metrics of ``episodes`` episodes of the scenario ``env_kwargs`` flown by ``policy`` (a model or planner):
    episode i is seeded ``seed + i``, each on its own copy of the batched VecEnv (up to :data:`MAX_COPIES` at once).
    """
    if episodes < 1:
        raise ValueError(f"episodes={episodes} is invalid; allowed: an integer >= 1.")
    n_agents = METSConfig.from_kwargs(**env_kwargs).n_uavs
    venv = build_vec_env(min(episodes, MAX_COPIES), monitor=False, **env_kwargs)
    results: list[dict[str, float]] = []
    try:
        while len(results) < episodes:
            n = min(episodes - len(results), MAX_COPIES)
            results += evaluate_team(policy, venv, n, n_agents, deterministic, seed=seed + len(results), one_per_copy=True)
    finally:
        venv.close()
    return results


def _batch(obs: dict, agents: list[str]):
    first = obs[agents[0]]
    if isinstance(first, dict):
        return {k: np.stack([obs[a][k] for a in agents]) for k in first}
    return np.stack([obs[a] for a in agents])


def pettingzoo_flight(policy: Any, env: Any, seed: int, deterministic: bool = True):
    """Fly one episode of the PettingZoo env ``env`` (reset with ``seed``) with ``policy``, yielding after the reset
    (None) and after each step (the UAVs' actions, (n_uavs,), and the observation batch they were chosen on): the
    caller reads the env between steps. A recurrent policy carries its state; one that takes action masks
    (:func:`wants_action_masks`) gets the env's."""
    obs, _ = env.reset(seed=seed)
    agents = list(env.possible_agents)
    masked, state, starts = wants_action_masks(policy), None, np.ones(len(agents), dtype=bool)
    yield None
    while env.agents:
        masks = {"action_masks": env.action_masks()} if masked else {}
        batch = _batch(obs, agents)
        actions, state = policy.predict(batch, state=state, episode_start=starts, deterministic=deterministic, **masks)
        actions = np.asarray(actions).reshape(-1)
        starts = np.zeros(len(agents), dtype=bool)
        obs, _, _, _, _ = env.step(dict(zip(agents, actions.tolist())))
        yield actions, batch


def record_flight(
    policy: Any,
    env_kwargs: dict[str, Any],
    seed: int,
    deterministic: bool = True,
    gif: str | None = None,
    fps: int = 5,
    picture: str | None = None,
    steps: Sequence[int] | None = None,
) -> dict[int, np.ndarray]:
    """Fly one episode (seeded ``seed``) and draw it: every frame to the animated ``gif`` (the reset picture, then
    one per step), the last one to ``picture`` (PNG). Returns the frames after the given ``steps`` (step 0: the
    reset), all of them when None. The PettingZoo env draws it: the batched VecEnv resets a copy as its episode
    ends, before its last step could be drawn."""
    env = mets_v1.parallel_env(render_mode="rgb_array", **env_kwargs)
    wanted = None if steps is None else {s for s in steps if s <= env.config.max_steps}
    frames: list[np.ndarray] = []
    kept: dict[int, np.ndarray] = {}
    for t, _ in enumerate(pettingzoo_flight(policy, env, seed, deterministic)):  # t = 0: the reset
        keep = wanted is None or t in wanted
        drawn = gif or keep  # a frame costs a matplotlib drawing: only those asked for
        if drawn:
            frames.append(env.render())
            if keep:
                kept[t] = frames[-1]
        if wanted is not None and not (gif or picture) and t >= max(wanted, default=0):
            break
    if picture:
        import matplotlib.image

        last = frames[-1] if drawn else env.render()  # the episode's last step
        os.makedirs(os.path.dirname(os.path.abspath(picture)), exist_ok=True)
        matplotlib.image.imsave(picture, last)
    env.close()
    if gif:
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        os.makedirs(os.path.dirname(os.path.abspath(gif)), exist_ok=True)
        images[0].save(gif, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return kept


def final_evaluation(algo: str, model_path: str, episodes: int) -> list[str]:
    """``train --final-eval N``: the saved model flown for ``episodes`` episodes (seeds 0..N-1, deterministic), as
    printable lines (mean ± std of each metric)."""
    from sb3_mets.runs.evaluation.policies import load_policy
    from sb3_mets.runs.evaluation.stats import report_lines

    policy, env_kwargs = load_policy(algo, model_path, {})
    results = fly(policy, env_kwargs, episodes, seed=0)
    head = f"\nfinal evaluation of {model_path}: {episodes} episodes (seeds 0..{episodes - 1}), deterministic, mean ± std"
    return [head, *report_lines(results, episodes=False)]
