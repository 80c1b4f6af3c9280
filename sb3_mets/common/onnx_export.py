"""The decentralized actor of a trained model as ONNX, with its observation layout (``actor.json``), and
observations of a scenario to check it on (what ``python -m sb3_mets.export`` and the latency benchmark use)."""

from __future__ import annotations

import io
import os
import warnings
from typing import Any

import numpy as np

__all__ = ["export_actor", "sample_observations"]


def export_actor(model: Any, out: str, algo: str, env_kwargs: dict[str, Any]) -> tuple[str, str]:
    """Write ``out`` (ONNX) and its layout JSON beside it (both atomically); returns their paths."""
    import torch as th

    from sb3_mets.common.io import atomic_open, write_json
    from sb3_mets.deploy import LAYOUT_FORMAT
    from sb3_mets.envs import METSConfig
    from sb3_mets.envs.core import ACTION_DELTAS, ACTION_NAMES
    from sb3_mets.envs.layout import ObservationLayout
    from sb3_mets.version import __version__

    policy = model.policy
    module = policy.actor_module().eval()
    config = METSConfig.from_kwargs(**env_kwargs)
    dummy = th.zeros(1, policy.obs_size, dtype=th.float32)
    buf = io.BytesIO()
    with warnings.catch_warnings():  # the TorchScript exporter: no onnxscript needed (torch's newer exporter needs it)
        warnings.simplefilter("ignore", category=DeprecationWarning)
        th.onnx.export(
            module,
            (dummy,),
            buf,
            dynamo=False,
            input_names=["obs"],
            output_names=["scores"],
            dynamic_axes={"obs": {0: "n"}, "scores": {0: "n"}},
            opset_version=17,
        )
    with atomic_open(out, "wb") as f:
        f.write(buf.getvalue())
    layout = {
        "format": LAYOUT_FORMAT,
        "algo": algo,
        "sb3_mets_version": __version__,
        "input": {"name": "obs", "shape": [None, policy.obs_size], "dtype": "float32"},
        "output": {"name": "scores", "kind": policy.actor_output, "n_actions": 9},
        "decision": "argmax of scores",
        "actions": [
            {"index": i, "name": n, "dx": int(d[0]), "dy": int(d[1])}
            for i, (n, d) in enumerate(zip(ACTION_NAMES, ACTION_DELTAS))
        ],
        "observation_layout": ObservationLayout.of(config).as_dict(),
        "env_config": config.to_dict(),
    }
    json_path = os.path.splitext(out)[0] + ".json"
    write_json(json_path, layout)
    return out, json_path


def sample_observations(env_kwargs: dict[str, Any], n: int, seed: int = 0) -> np.ndarray:
    """``n`` flat observations of random-policy episodes of the scenario."""
    from sb3_mets.envs import mets_v1

    kwargs = {**env_kwargs, "obs_type": "flat"}
    env = mets_v1.parallel_env(**kwargs)
    rng = np.random.default_rng(seed)
    out, episode = [], 0
    obs, _ = env.reset(seed=seed)
    while len(out) * env.config.n_uavs < n:
        out.append(np.stack([obs[a] for a in env.possible_agents]))
        obs, _, _, truncations, _ = env.step({a: int(rng.integers(9)) for a in env.agents})
        if not env.agents:
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
    return np.concatenate(out)[:n].astype(np.float32)
