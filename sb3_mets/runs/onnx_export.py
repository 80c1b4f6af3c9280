"""The decentralized actor of a trained model as ONNX, with its observation layout (``actor.json``), and
observations of a scenario to check it on (what ``python -m sb3_mets.export`` and the latency benchmark use)."""

from __future__ import annotations

import io
import os
import warnings
from typing import Any

import numpy as np

__all__ = ["export_actor", "sample_observations", "actor_of", "actor_obs_type"]


def export_actor(model: Any, out: str, algo: str, env_kwargs: dict[str, Any]) -> tuple[str, str]:
    """Write ``out`` (ONNX) and its layout JSON beside it (both atomically); returns their paths.

    The layout's ``env_id`` and ``env_config`` describe the env the actor reads: the model's scenario with the
    observation its actor reads (``obs_type`` "flat", or "ego" for an ego model), what
    :meth:`sb3_mets.deploy.OnnxActor.make_env` builds; ``scenario_ranges``: what an ego model trained over."""
    import torch as th

    from sb3_mets.common.records.io import atomic_open, write_json
    from sb3_mets.deploy import LAYOUT_FORMAT
    from sb3_mets.envs import METSConfig
    from sb3_mets.envs.core import ACTION_DELTAS, ACTION_NAMES
    from sb3_mets.envs.ego import EgoLayout
    from sb3_mets.envs.layout import ObservationLayout
    from sb3_mets.envs.registration import ENV_ID
    from sb3_mets.version import __version__

    policy = model.policy
    module, obs_size, output_kind = actor_of(policy, algo)
    module.eval()
    config = METSConfig.from_kwargs(**{**env_kwargs, "obs_type": actor_obs_type(env_kwargs), "scenario_ranges": None})
    dummy = th.zeros(1, obs_size, dtype=th.float32)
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
        "input": {"name": "obs", "shape": [None, obs_size], "dtype": "float32"},
        "output": {"name": "scores", "kind": output_kind, "n_actions": 9},
        "decision": "argmax of scores",
        # trained with the env's action masks (MaskablePPO, mask_known_obstacles): its decisions were taken over
        # the moves that do not end within d_safe of a known obstacle; the scores here are unmasked
        "trained_with_action_masks": bool(getattr(model, "mask_known_obstacles", False) or algo == "ippo_masked"),
        "actions": [
            {"index": i, "name": n, "dx": int(d[0]), "dy": int(d[1])}
            for i, (n, d) in enumerate(zip(ACTION_NAMES, ACTION_DELTAS))
        ],
        "observation_layout": (EgoLayout if config.obs_type == "ego" else ObservationLayout).of(config).as_dict(),
        "env_id": ENV_ID,
        "env_config": config.to_dict(),
        "scenario_ranges": getattr(model, "scenario_ranges", None),
    }
    json_path = os.path.splitext(out)[0] + ".json"
    write_json(json_path, layout)
    return out, json_path


def actor_obs_type(env_kwargs: dict[str, Any]) -> str:
    """The observation a decentralized actor reads: the ego one for a model on ``"ego"``/``"ego_dict"``, else the
    flat one (a ``"dict"`` model's actor reads its ``"obs"``, the flat vector)."""
    return "ego" if env_kwargs.get("obs_type") in ("ego", "ego_dict") else "flat"


def actor_of(policy: Any, algo: str):
    """(module, obs_size, output kind) of a policy's decentralized actor, flat observation (n, obs_size) -> scores
    (n, 9): an sb3_mets policy's ``actor_module()``, or the features extractor, policy MLP and action head of
    SB3's ``ActorCriticPolicy`` (PPO) and sb3-contrib's ``MaskableActorCriticPolicy`` (MaskablePPO). A recurrent
    actor (RecurrentPPO's LSTM) is refused: its decision depends on a state that this single-input graph does not
    carry."""
    from torch import nn

    if hasattr(policy, "actor_module"):
        return policy.actor_module(), policy.obs_size, policy.actor_output
    if getattr(policy, "lstm_actor", None) is not None:
        raise ValueError(
            f"--algo {algo}: the actor is recurrent (an LSTM whose state carries from step to step), which this "
            "exporter (flat observation in, scores out, no state) cannot represent; allowed: a feed-forward actor "
            "(ippo, ippo_masked, the MAPPO family, iql, qmix, maddpg, matd3)."
        )
    feed_forward = all(hasattr(policy, name) for name in ("mlp_extractor", "action_net", "pi_features_extractor"))
    if feed_forward and len(policy.observation_space.shape) == 1:  # ActorCriticPolicy, MaskableActorCriticPolicy
        extractor = policy.pi_features_extractor if not policy.share_features_extractor else policy.features_extractor
        module = nn.Sequential(extractor, policy.mlp_extractor.policy_net, policy.action_net)
        return module, policy.observation_space.shape[0], "logits"
    raise ValueError(f"--algo {algo}: no exportable actor in {type(policy).__name__}; allowed: a flat-observation actor.")


def sample_observations(env_kwargs: dict[str, Any], n: int, seed: int = 0) -> np.ndarray:
    """``n`` observations, as the actor reads them (:func:`actor_obs_type`), of random-policy episodes of the
    scenario."""
    from sb3_mets.envs import mets_v1

    kwargs = {**env_kwargs, "obs_type": actor_obs_type(env_kwargs), "scenario_ranges": None}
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
