"""The Ray grid's benchmark (``python -m sb3_mets.benchmark grid``): wall time of equal tiny trainings as tasks
of a local Ray with 1 and with 2 workers."""

from __future__ import annotations

import os
import tempfile
import time

__all__ = ["bench_grid", "run_grid_benchmarks"]


def bench_grid(workers: int, tmpdir: str, jobs: int = 4, budget: int = 6000) -> float:
    """Wall seconds of ``jobs`` equal tiny trainings (mappo, ``budget`` agent-steps) as tasks of a local Ray with
    ``workers`` CPUs."""
    from sb3_mets.experiments.jobs import TrainJob, run_ray

    out = os.path.join(tmpdir, f"grid_{workers}")
    grid = [TrainJob("mappo", seed, budget, out, budget, 1, ("n_envs:2", "n_steps:100")) for seed in range(jobs)]
    t0 = time.perf_counter()
    _, failures = run_ray(grid, "local", report=lambda line: None, local_cpus=workers)  # it imports ray (for a local
    seconds = time.perf_counter() - t0  # head, with the settings that one needs): imported here only after it
    import ray

    ray.shutdown()
    if failures:
        raise RuntimeError("; ".join(failures))
    return seconds


def run_grid_benchmarks(env_kwargs: dict, seconds: float, repeats: int) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmpdir:
        for workers in (1, 2):
            wall = bench_grid(workers, tmpdir)
            rows.append({"benchmark": "grid", "ray_workers": workers, "trainings": 4, "wall_s": wall})
            print(f"  4 tiny trainings on {workers} local Ray worker(s): {wall:.1f} s", flush=True)
    rows.append({"benchmark": "grid", "speedup": rows[0]["wall_s"] / rows[1]["wall_s"]})
    print(f"  speed-up with 2 workers: {rows[-1]['speedup']:.2f}x", flush=True)
    return rows
