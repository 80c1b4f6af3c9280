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
import sys

from sb3_mets.cli import ArgumentParser, CLIError, RunError, add_policy_arguments, policy_from_arguments
from sb3_mets.runs.onnx_export import export_actor, sample_observations

__all__ = ["build_parser", "export_actor", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="python -m sb3_mets.export", description=__doc__.split("\n")[0])
    add_policy_arguments(parser, episodes=None, planners=False)
    parser.add_argument("--out", default="actor.onnx", help="the ONNX file (its layout: the same name, .json)")
    parser.add_argument("--check", type=int, default=2000, help="observations to compare SB3 and ONNX Runtime on")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        from sb3_mets.algos import PLANNERS

        if args.algo in PLANNERS:
            raise CLIError(f"--algo {args.algo} is a planner, not a network: nothing to export.")
        model, env_kwargs, model_path = policy_from_arguments(parser, args)
        onnx_path, json_path = export_actor(model, args.out, args.algo, env_kwargs)
        from sb3_mets.deploy import OnnxActor

        obs = sample_observations(env_kwargs, args.check, seed=0)
        expected = model.predict(obs, deterministic=True)[0]
        got = OnnxActor(onnx_path).predict(obs)[0]
        agree = float((expected == got).mean())
    except ImportError as err:
        print(f"error: {err.name} is missing; install the deploy extra: pip install 'sb3_mets[deploy]'.", file=sys.stderr)
        return 2
    except (RunError, ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {onnx_path} and {json_path} ({args.algo} actor from {model_path})")
    print(f"check: ONNX Runtime and SB3 agree on {agree:.2%} of {len(obs)} observations (deterministic actions)")
    return 0 if agree == 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
