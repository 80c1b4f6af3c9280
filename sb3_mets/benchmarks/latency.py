"""The decision-time benchmark (``python -m sb3_mets.benchmark latency``): one UAV's decision of a loaded actor on
Fig. 11's cases, SB3 and ONNX, and EGO-MAPPO's one model on two of them."""

from __future__ import annotations

import importlib.util
import statistics
import tempfile

from sb3_mets.benchmarks.measure import FIG11_CASES, bench_ego_latency, bench_latency

__all__ = ["run_latency_benchmarks"]


def run_latency_benchmarks(env_kwargs: dict, seconds: float, repeats: int) -> list[dict]:
    rows = []
    cases = FIG11_CASES
    runtimes = ["sb3"] + (["onnx"] if importlib.util.find_spec("onnxruntime") else [])
    with tempfile.TemporaryDirectory() as tmpdir:
        for n_uavs, grid in cases:
            for runtime in runtimes:
                per = [bench_latency(n_uavs, grid, 300, tmpdir, onnx=runtime == "onnx") for _ in range(repeats)]
                row = {
                    "benchmark": "latency",
                    "runtime": runtime,
                    "n_uavs": n_uavs,
                    "grid": grid,
                    "ms_per_uav": 1e3 * statistics.median(per),
                    "repeats_ms": [1e3 * p for p in per],
                }
                rows.append(row)
                print(
                    f"  {n_uavs:2d} UAVs  {grid}x{grid} grid  {runtime:4s}  {row['ms_per_uav']:.3f} ms per UAV decision",
                    flush=True,
                )
        for n_uavs, grid in [(3, 20), (8, 40)]:  # EGO-MAPPO: one model for both
            per = [bench_ego_latency(n_uavs, grid, 300, tmpdir) for _ in range(repeats)]
            decision, observation = (statistics.median(p[i] for p in per) for i in (0, 1))
            row = {"benchmark": "latency", "runtime": "sb3", "algo": "ego_mappo", "n_uavs": n_uavs, "grid": grid}
            rows.append(row | {"ms_per_uav": 1e3 * decision, "observation_ms_per_uav": 1e3 * observation})
            print(
                f"  {n_uavs:2d} UAVs  {grid}x{grid} grid  ego_mappo  {1e3 * decision:.3f} ms per UAV decision, "
                f"{1e3 * observation:.3f} ms per UAV of the ego observation",
                flush=True,
            )
    return rows
