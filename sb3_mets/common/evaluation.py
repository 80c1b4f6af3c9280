"""Team-episode evaluation of a model or planner on a parameter-shared METS VecEnv.

SB3's ``evaluate_policy`` counts one episode per VecEnv slot; here a slot is a UAV, so it would count each
team episode N_u times. This counts the episodes of env copies and returns their METS metrics (SPEC §4).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_mets.envs.core import METRIC_KEYS

__all__ = ["evaluate_team", "summarize", "report_lines"]


def evaluate_team(
    model: Any,
    venv: Any,
    n_episodes: int,
    n_agents: int,
    deterministic: bool = True,
    seed: int | None = None,
) -> list[dict[str, float]]:
    """Run ``model.predict`` on ``venv`` until ``n_episodes`` team episodes have ended.

    :param model: anything with SB3's ``predict(obs, state, episode_start, deterministic)``
    :param venv: a METS VecEnv (``make_vec_env``) whose slots come in teams of ``n_agents``
    :param n_episodes: team episodes to collect (the first to end, copies in index order at each step)
    :param n_agents: UAVs per env copy
    :param deterministic: deterministic actions
    :param seed: reseed the env before starting (copy i gets ``seed + i``), for a reproducible evaluation
    :return: the episodes' metrics, in the order they ended
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes={n_episodes} is invalid; allowed: an integer >= 1.")
    if seed is not None:
        venv.seed(seed)
    obs = venv.reset()
    n_copies = venv.num_envs // n_agents
    state, starts = None, np.ones(venv.num_envs, dtype=bool)
    results: list[dict[str, float]] = []
    while len(results) < n_episodes:
        actions, state = model.predict(obs, state=state, episode_start=starts, deterministic=deterministic)
        obs, _, dones, infos = venv.step(actions)
        starts = dones
        for c in range(n_copies):
            i = c * n_agents
            if dones[i] and len(results) < n_episodes:
                results.append({k: infos[i][k] for k in METRIC_KEYS})
    return results


def summarize(results: list[dict[str, float]]) -> dict[str, tuple[float, float]]:
    """Mean and standard deviation of each metric."""
    return {k: (float(np.mean([r[k] for r in results])), float(np.std([r[k] for r in results]))) for k in METRIC_KEYS}


def report_lines(results: list[dict[str, float]]) -> list[str]:
    """Printable lines: one per episode with its metrics, then each metric's mean ± std."""

    def fmt(v) -> str:
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    lines = [f"  episode {i + 1:3d}  " + "  ".join(f"{k} {fmt(r[k])}" for k in METRIC_KEYS) for i, r in enumerate(results)]
    lines.append("mean ± std:")
    lines += [f"  {k:15s} {m:9.3f} ± {s:.3f}" for k, (m, s) in summarize(results).items()]
    return lines
