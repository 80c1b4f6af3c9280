"""Facts of the machine a figure was measured on, and the decision time of a loaded actor (Fig. 11): what
``python -m sb3_mets.benchmark`` and the paper's protocol both report."""

from __future__ import annotations

import os
import platform
import statistics
import time
from typing import Any

import numpy as np

from sb3_mets.runs.folders.files import default_config_path, read_zoo_entry

__all__ = ["FIG11_CASES", "machine_info", "bench_latency", "bench_ego_latency"]

#: Fig. 11's cases, (UAVs, map side): 3–10 UAVs on the 20 × 20 map, and 3 UAVs on maps of side 30, 40 and 50
FIG11_CASES = tuple([(u, 20) for u in range(3, 11)] + [(3, g) for g in (30, 40, 50)])


def machine_info() -> dict[str, Any]:
    import gymnasium
    import pettingzoo
    import stable_baselines3
    import supersuit
    import torch

    from sb3_mets.version import __version__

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
        "sb3_mets": __version__,
    }


def bench_latency(n_uavs: int, grid: int, calls: int, tmpdir: str, onnx: bool = False) -> float:
    """Median seconds per UAV decision: one UAV's observation -> ``predict`` -> its action, of a saved and loaded
    ETS-MAPPO model (or, with ``onnx``, of its actor exported to ONNX and run by :class:`~sb3_mets.deploy.OnnxActor`)."""
    import torch as th

    from sb3_mets.envs import build_vec_env
    from sb3_mets.mappo import ETSMAPPO

    venv = build_vec_env(1, seed=0, obs_type="dict", gcla=True, n_uavs=n_uavs, grid_size=(grid, grid))
    path = os.path.join(tmpdir, f"ets_{n_uavs}_{grid}.zip")
    ETSMAPPO("MAPPOPolicy", venv, n_steps=10, seed=0).save(path)
    model = ETSMAPPO.load(path, device="cpu")
    obs = venv.reset()
    one = {"obs": obs["obs"][0], "state": obs["state"][0]}  # one UAV's observation
    if onnx:
        from sb3_mets.deploy import OnnxActor
        from sb3_mets.runs.onnx_export import export_actor

        onnx_path, _ = export_actor(model, os.path.join(tmpdir, f"ets_{n_uavs}_{grid}.onnx"), "ets_mappo", model.env_config)
        model, one = OnnxActor(onnx_path), one["obs"]
    times = []
    with th.inference_mode():
        for _ in range(calls):
            t0 = time.perf_counter()
            model.predict(one, deterministic=True)
            times.append(time.perf_counter() - t0)
    venv.close()
    return statistics.median(times)


def bench_ego_latency(
    n_uavs: int, grid: int, calls: int, tmpdir: str, model_path: str | None = None, onnx: bool = False
) -> tuple[float, float]:
    """(median seconds per UAV decision, median seconds per UAV of the ego observation) of an EGO-MAPPO model: its
    ``predict`` on one UAV's ego observation (the same size for every team and map), and the env's ego
    observation of the whole team divided by the UAVs (what grows with the map and the team).

    :param model_path: a trained model to time (its scenario values, this team and map); None: a new one on the
        zoo config's env values, saved and loaded
    :param onnx: time the model's actor exported to ONNX and run by :class:`~sb3_mets.deploy.OnnxActor` instead
    """
    import torch as th

    from sb3_mets.envs import build_vec_env
    from sb3_mets.mappo import EgoMAPPO

    scenario = {"n_uavs": n_uavs, "grid_size": (grid, grid)}
    if model_path is None:  # the config's observation (with its team plan), on this team and map
        config = read_zoo_entry(default_config_path("ego_mappo"), algo="ego_mappo").get("env_kwargs") or {}
        config = {k: v for k, v in config.items() if k != "scenario_ranges"}
        venv = build_vec_env(1, seed=0, **{**config, "obs_type": "ego_dict", **scenario})
        model_path = os.path.join(tmpdir, f"ego_{n_uavs}_{grid}.zip")
        EgoMAPPO("MAPPOPolicy", venv, n_steps=10, seed=0).save(model_path)
        venv.close()
    model = EgoMAPPO.load(model_path, device="cpu")
    venv = build_vec_env(1, seed=0, **{**model.env_config, **scenario})
    obs = venv.reset()
    one = {"obs": obs["obs"][0], "state": obs["state"][0]}
    if onnx:
        from sb3_mets.deploy import OnnxActor
        from sb3_mets.runs.onnx_export import export_actor

        onnx_path, _ = export_actor(model, os.path.join(tmpdir, f"ego_{n_uavs}_{grid}.onnx"), "ego_mappo", model.env_config)
        model, one = OnnxActor(onnx_path), one["obs"]
    core = venv.unwrapped.core
    decisions, observations = [], []
    with th.inference_mode():
        for _ in range(calls):
            t0 = time.perf_counter()
            model.predict(one, deterministic=True)
            t1 = time.perf_counter()
            core.observe()
            observations.append((time.perf_counter() - t1) / n_uavs)
            decisions.append(t1 - t0)
    venv.close()
    return statistics.median(decisions), statistics.median(observations)
