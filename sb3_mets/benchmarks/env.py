"""The env's benchmark (``python -m sb3_mets.benchmark env``): agent-steps per second of random rollouts on the
PettingZoo env and the VecEnvs, and the resident memory of a fresh process running the native VecEnv
(:mod:`~sb3_mets.benchmarks.memory_probe`)."""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["pin", "bench_pettingzoo", "bench_vec_env", "run_env_benchmarks", "print_row"]


def pin(cores: int) -> str:
    try:
        available = sorted(range(os.cpu_count() or 1))
        os.sched_setaffinity(0, set(available[:cores]))
        return f"pinned to core(s) {sorted(os.sched_getaffinity(0))}"
    except (AttributeError, OSError):
        return "not pinned (no sched_setaffinity here)"


def _median_rate(run_once: Callable[[], tuple[int, float]], repeats: int) -> tuple[float, list[float]]:
    rates = []
    for _ in range(repeats):
        n, dt = run_once()
        rates.append(n / dt)
    return statistics.median(rates), rates


def bench_pettingzoo(env_kwargs: dict, seconds: float, repeats: int, seed: int = 0) -> tuple[float, list[float]]:
    from sb3_mets.envs import mets_v1

    env = mets_v1.parallel_env(**env_kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    agents = env.possible_agents
    # actions drawn ahead of time, so that the figure is the env's, not the generator's
    plan = [dict(zip(agents, row.tolist())) for row in rng.integers(0, env.action_space(agents[0]).n, (4096, len(agents)))]

    def run_once():
        n, k, t0 = 0, 0, time.perf_counter()
        while True:
            for _ in range(200):
                if not env.agents:
                    env.reset()
                env.step(plan[k % 4096])
                k += 1
            n += 200 * len(agents)
            dt = time.perf_counter() - t0
            if dt >= seconds:
                return n, dt

    run_once()  # warm-up
    return _median_rate(run_once, repeats)


def bench_vec_env(make: Callable[[], Any], seconds: float, repeats: int, seed: int = 0) -> tuple[float, list[float]]:
    venv = make()
    venv.reset()
    rng = np.random.default_rng(seed)
    plan = rng.integers(0, venv.action_space.n, (256, venv.num_envs))

    def run_once():
        n, k, t0 = 0, 0, time.perf_counter()
        while True:
            for _ in range(20):
                venv.step(plan[k % 256])
                k += 1
            n += 20 * venv.num_envs
            dt = time.perf_counter() - t0
            if dt >= seconds:
                return n, dt

    run_once()
    result = _median_rate(run_once, repeats)
    venv.close()
    return result


def run_env_benchmarks(env_kwargs: dict, seconds: float, repeats: int) -> list[dict[str, Any]]:
    from sb3_mets.envs import build_vec_env

    rows = []
    median, rates = bench_pettingzoo(env_kwargs, seconds, repeats)
    rows.append({"benchmark": "env", "path": "pettingzoo", "copies": 1, "agent_steps_per_s": median, "repeats": rates})
    print_row(rows[-1])
    for kind, copies_list in (("supersuit", (1, 16, 64)), ("native", (1, 16, 64, 256))):
        for copies in copies_list:
            median, rates = bench_vec_env(
                lambda c=copies, k=kind: build_vec_env(c, seed=0, vec_env=k, **env_kwargs), seconds, repeats
            )
            row = {"benchmark": "env", "path": kind, "copies": copies, "agent_steps_per_s": median, "repeats": rates}
            if kind == "native" and copies == 256:
                row.update(_native_memory(copies, env_kwargs))
            rows.append(row)
            print_row(row)
    speed = {(r["path"], r["copies"]): r["agent_steps_per_s"] for r in rows}
    print(f"  native / supersuit at 64 copies: {speed[('native', 64)] / speed[('supersuit', 64)]:.1f}x")
    big = rows[-1]
    print(
        f"  resident memory, fresh process, native VecEnv at 256 copies after 1,000 steps: {big['rss_mb']:.0f} MB, "
        f"of which {big['rss_imports_mb']:.0f} MB before it was made (Python, NumPy and SB3, which imports torch): "
        f"the VecEnv itself {big['rss_mb'] - big['rss_imports_mb']:.0f} MB"
    )
    print(
        f"  the same env without SB3 (METSBatchEnv, no torch), fresh process, 256 copies after 1,000 steps: "
        f"{big['rss_batch_mb']:.0f} MB"
    )
    return rows


def _native_memory(copies: int, env_kwargs: dict) -> dict[str, float]:
    """Resident memory of a fresh process running the native VecEnv (SB3's ``METSVecEnv``, ``rss_mb``, of which
    ``rss_imports_mb`` before it was made) and of one running the same env without SB3 (``METSBatchEnv``,
    ``rss_batch_mb``: no torch)."""

    def probe(kind: str) -> dict[str, float]:
        args = [sys.executable, "-m", "sb3_mets.benchmarks.memory_probe", str(copies), json.dumps(env_kwargs), kind]
        return json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1])

    sb3, batch = probe("sb3"), probe("batch")
    return {**sb3, "rss_batch_mb": batch["rss_mb"], "rss_batch_imports_mb": batch["rss_imports_mb"]}


def print_row(row: dict[str, Any]) -> None:
    spread = f"(min {min(row['repeats']):,.0f}, max {max(row['repeats']):,.0f})"
    print(
        f"  {row['path']:20s} copies {row['copies']:4d}   {row['agent_steps_per_s']:12,.0f} agent-steps/s   {spread}",
        flush=True,
    )
