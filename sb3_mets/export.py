"""Export a trained actor to ONNX, with its observation layout, for deployment without pickle or torch.

    python -m sb3_mets.export --algo ets_mappo --model logs/ets_mappo/METS-v1_1/METS-v1.zip --out actor.onnx
    python -m sb3_mets.export --algo qmix -f logs --exp-id 2 --out qmix_actor.onnx

Writes ``actor.onnx`` (the decentralized actor: flat observation (n, obs_size) -> the 9 moves' logits, or
Q-values for IQL/QMIX) and ``actor.json`` (the layout: input size, each part's slice of the observation,
the moves, the scenario), then checks that ONNX Runtime gives the SB3 model's deterministic actions on
``--check`` observations of the model's scenario. Run it with :class:`sb3_mets.deploy.OnnxActor`.
"""

from __future__ import annotations

import argparse
import io
import os
import sys
import warnings
from typing import Any

import numpy as np

from sb3_mets.common.cli import CLIError

__all__ = ["export_actor", "main"]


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


def main(argv: list[str] | None = None) -> int:
    from sb3_mets.enjoy import add_policy_arguments, policy_from_arguments

    parser = argparse.ArgumentParser(prog="python -m sb3_mets.export", description=__doc__.split("\n")[0])
    add_policy_arguments(parser, episodes=1)
    parser.add_argument("--out", default="actor.onnx", help="the ONNX file (its layout: the same name, .json)")
    parser.add_argument("--check", type=int, default=2000, help="observations to compare SB3 and ONNX Runtime on")
    args = parser.parse_args(argv)
    try:
        from sb3_mets.algos import PLANNERS

        if args.algo in PLANNERS:
            raise CLIError(f"--algo {args.algo} is a planner, not a network: nothing to export.")
        model, env_kwargs, model_path = policy_from_arguments(parser, args)
        onnx_path, json_path = export_actor(model, args.out, args.algo, env_kwargs)
        from sb3_mets.deploy import OnnxActor

        obs = sample_observations(env_kwargs, args.check, seed=args.seed)
        expected = model.predict(obs, deterministic=True)[0]
        got = OnnxActor(onnx_path).predict(obs)[0]
        agree = float((expected == got).mean())
    except ImportError as err:
        print(f"error: {err.name} is missing; install the deploy extra: pip install 'sb3_mets[deploy]'.", file=sys.stderr)
        return 2
    except (CLIError, ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {onnx_path} and {json_path} ({args.algo} actor from {model_path})")
    print(f"check: ONNX Runtime and SB3 agree on {agree:.2%} of {len(obs)} observations (deterministic actions)")
    return 0 if agree == 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
