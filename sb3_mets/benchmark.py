"""Benchmarks: ``python -m sb3_mets.benchmark env [--json out.json]``.

``env``: agent-steps per second of random rollouts on the default METS-v0 scenario, for the PettingZoo env
alone and through the SuperSuit VecEnv with 1 and 16 copies. Each figure is the median of ``--repeats``
timed runs of at least ``--seconds`` each, pinned to ``--cores`` CPU cores (1 by default), printed beside
the machine's core count and the library versions. ``all`` runs every benchmark there is.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from sb3_mets.common.cli import StoreDict


def _pin(cores: int) -> str:
    os.environ.setdefault("OMP_NUM_THREADS", str(cores))
    try:
        available = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, set(available[:cores]))
        return f"pinned to core(s) {sorted(os.sched_getaffinity(0))}"
    except (AttributeError, OSError):
        return "not pinned (no sched_setaffinity here)"


def machine_info() -> dict[str, Any]:
    import gymnasium
    import pettingzoo
    import stable_baselines3
    import supersuit
    import torch

    import sb3_mets

    return {
        "cpu_count": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gymnasium.__version__,
        "pettingzoo": pettingzoo.__version__,
        "supersuit": getattr(supersuit, "__version__", "?"),
        "sb3_mets": sb3_mets.__version__,
    }


def _median_rate(run_once: Callable[[], tuple[int, float]], repeats: int) -> tuple[float, list[float]]:
    rates = []
    for _ in range(repeats):
        n, dt = run_once()
        rates.append(n / dt)
    return statistics.median(rates), rates


def bench_pettingzoo(env_kwargs: dict, seconds: float, repeats: int, seed: int = 0) -> tuple[float, list[float]]:
    from sb3_mets.envs import mets_v0

    env = mets_v0.parallel_env(**env_kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    agents = env.possible_agents
    # actions drawn ahead of time, so that the figure is the env's, not the generator's
    plan = [dict(zip(agents, row.tolist())) for row in rng.integers(0, 9, (4096, len(agents)))]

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
    plan = rng.integers(0, 9, (256, venv.num_envs))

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
    from sb3_mets.envs import make_vec_env

    rows = []
    median, rates = bench_pettingzoo(env_kwargs, seconds, repeats)
    rows.append({"benchmark": "env", "path": "pettingzoo", "copies": 1, "agent_steps_per_s": median, "repeats": rates})
    _print_row(rows[-1])
    for copies in (1, 16):
        median, rates = bench_vec_env(lambda c=copies: make_vec_env(c, seed=0, **env_kwargs), seconds, repeats)
        rows.append({"benchmark": "env", "path": "supersuit", "copies": copies, "agent_steps_per_s": median, "repeats": rates})
        _print_row(rows[-1])
    return rows


def _print_row(row: dict[str, Any]) -> None:
    spread = f"(min {min(row['repeats']):,.0f}, max {max(row['repeats']):,.0f})"
    print(
        f"  {row['path']:12s} copies {row['copies']:4d}   {row['agent_steps_per_s']:12,.0f} agent-steps/s   {spread}",
        flush=True,
    )


BENCHMARKS = {"env": run_env_benchmarks}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_mets.benchmark", description=__doc__.split("\n")[0])
    parser.add_argument("which", choices=[*BENCHMARKS, "all"], help="what to measure")
    parser.add_argument("--json", default=None, help="also write the figures to this JSON file")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per figure (the median is reported)")
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum length of one timed run")
    parser.add_argument("--cores", type=int, default=1, help="CPU cores to pin the benchmark to")
    parser.add_argument("--env-kwargs", nargs="*", action=StoreDict, default={}, help="scenario values, key:value")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.seconds <= 0 or args.cores < 1:
        parser.error("--repeats and --cores must be >= 1 and --seconds > 0.")
    pinned = _pin(args.cores)
    info = machine_info()
    print(f"machine: {info['cpu_count']} cores ({info['processor']}), {pinned}")
    print("versions: " + ", ".join(f"{k} {v}" for k, v in info.items() if k not in ("cpu_count", "processor")))
    print(f"scenario: METS-v0 {args.env_kwargs or '(defaults)'}; median of {args.repeats} runs of >= {args.seconds} s\n")
    rows: list[dict[str, Any]] = []
    for name, bench in BENCHMARKS.items():
        if args.which in (name, "all"):
            print(f"[{name}]")
            rows += bench(args.env_kwargs, args.seconds, args.repeats)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": info, "pinned": pinned, "env_kwargs": args.env_kwargs, "results": rows}, f, indent=2)
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
