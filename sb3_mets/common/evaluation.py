"""Team-episode evaluation of a model or planner on a parameter-shared METS VecEnv.

SB3's ``evaluate_policy`` counts one episode per VecEnv slot; here a slot is a UAV, so it would count each
team episode N_u times. This counts the episodes of env copies and returns their METS metrics (SPEC §4).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sb3_mets.envs.core import METRIC_KEYS

__all__ = ["evaluate_team", "summarize", "report_lines", "mean_ci"]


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


def _t95(n: int) -> float:
    """Student-t 97.5% quantile for n - 1 degrees of freedom (a table: no SciPy needed for this one number)."""
    table = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}
    df = n - 1
    if df < 1:
        return math.nan
    if df in table:
        return table[df]
    return 1.96 + 2.4 / df  # within 0.3% of the exact quantile for df > 10


def mean_ci(values) -> tuple[float, float, float]:
    """(mean, std, 95% half-width of the mean) of ``values`` (std with n - 1; NaN half-width for one value)."""
    v = np.asarray(values, dtype=float)
    n = len(v)
    std = float(v.std(ddof=1)) if n > 1 else 0.0
    return float(v.mean()), std, (_t95(n) * std / math.sqrt(n)) if n > 1 else math.nan


def summarize(results: list[dict[str, float]]) -> dict[str, tuple[float, float]]:
    """Mean and standard deviation (n - 1) of each metric."""
    return {k: mean_ci([r[k] for r in results])[:2] for k in METRIC_KEYS}


def report_lines(results: list[dict[str, float]]) -> list[str]:
    """Printable lines: one per episode with its metrics, then each metric's mean ± std."""

    def fmt(v) -> str:
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    lines = [f"  episode {i + 1:3d}  " + "  ".join(f"{k} {fmt(r[k])}" for k in METRIC_KEYS) for i, r in enumerate(results)]
    lines.append("mean ± std:")
    lines += [f"  {k:19s} {m:9.3f} ± {s:.3f}" for k, (m, s) in summarize(results).items()]
    return lines
