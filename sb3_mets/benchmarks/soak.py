"""The soak benchmark (``python -m sb3_mets.benchmark soak``): the resident memory along 10,000 random episodes."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from sb3_mets.benchmarks.memory_probe import rss_mb

__all__ = ["soak", "run_soak_benchmarks"]


def soak(env_kwargs: dict, episodes: int, copies: int = 50, samples: int = 10, seed: int = 0) -> dict[str, Any]:
    """Run ``episodes`` random-policy episodes on the native VecEnv (``copies`` at once) and sample the resident
    memory ``samples`` times along the way: a leak shows as growth from the first sample to the last."""
    from sb3_mets.envs import build_vec_env

    venv = build_vec_env(copies, seed=seed, **env_kwargs)
    rng = np.random.default_rng(seed)
    venv.reset()
    done_episodes, rss, t0 = 0, [], time.perf_counter()
    every = max(episodes // samples, 1)
    next_sample = every
    while done_episodes < episodes:
        _, _, dones, _ = venv.step(rng.integers(0, venv.action_space.n, venv.num_envs))
        done_episodes += int(dones[:: venv.config.n_uavs].sum())
        if done_episodes >= next_sample:
            rss.append(rss_mb())
            next_sample += every
    venv.close()
    return {
        "benchmark": "soak",
        "path": f"native/{copies}",
        "episodes": done_episodes,
        "seconds": time.perf_counter() - t0,
        "rss_mb": rss,
        "growth_mb": rss[-1] - rss[0],
    }


def run_soak_benchmarks(env_kwargs: dict, seconds: float, repeats: int, episodes: int = 10_000) -> list[dict]:
    row = soak(env_kwargs, episodes)
    print(
        f"  {row['episodes']} episodes in {row['seconds']:.1f} s: resident memory "
        + " ".join(f"{m:.1f}" for m in row["rss_mb"])
        + f" MB (first to last sample: {row['growth_mb']:+.1f} MB)",
        flush=True,
    )
    return [row]
