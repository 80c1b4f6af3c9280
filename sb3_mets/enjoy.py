"""Fly a saved policy (or a planner) on METS-v1: episode metrics, and an animated GIF.

    python -m sb3_mets.enjoy --algo ets_mappo -f logs [--exp-id N] [--load-best] [--episodes 5] [--seed 0]
    python -m sb3_mets.enjoy --algo mappo --model path/to/model.zip --gif flight.gif
    python -m sb3_mets.enjoy --algo greedy_entropy --no-render --episodes 20

The scenario is the run's (from ``METS-v1/config.yml`` beside the model) updated by ``--env-kwargs``.
Episode i is seeded ``seed + i``; the GIF shows the first episode only (seed ``--seed``). Loading a ``.zip``
unpickles code: load only models you trust.
"""

from __future__ import annotations

import argparse
import sys

from sb3_mets.cli import ArgumentParser, RunError, add_policy_arguments, policy_from_arguments

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="python -m sb3_mets.enjoy", description=__doc__.split("\n")[0])
    add_policy_arguments(parser, episodes=5)
    gif = "write the first episode (seed --seed) as an animated GIF here; the others are flown, not drawn"
    parser.add_argument("--gif", default=None, help=gif)
    parser.add_argument("--no-render", action="store_true", help="no pictures (the default unless --gif)")
    return parser


def main(argv: list[str] | None = None) -> int:
    from sb3_mets.runs.evaluation.flights import fly, record_flight
    from sb3_mets.runs.evaluation.stats import report_lines

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        policy, env_kwargs, model_path = policy_from_arguments(parser, args)
        gif = None if args.no_render else args.gif
        results = fly(policy, env_kwargs, args.episodes, args.seed, not args.stochastic)
        if gif:
            record_flight(policy, env_kwargs, args.seed, not args.stochastic, gif=gif, steps=())
    except (RunError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    source = model_path or "planner"
    print(f"{args.algo} ({source}) on METS-v1 {env_kwargs}, {args.episodes} episodes from seed {args.seed}:")
    print("\n".join(report_lines(results)))
    if gif:
        print(f"wrote {gif}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
