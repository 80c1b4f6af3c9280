"""Evaluate a saved model (or a planner) on METS-v1: the metrics of the paper's Table 2, as CSV and JSON.

    python -m sb3_mets.evaluate --algo ets_mappo -f logs [--exp-id N | --model path.zip] [--load-best]
        [--episodes 20] [--seed 0] [--env-kwargs max_steps:100 n_targets:15] [--out PREFIX] [--stochastic]
        [--collisions]
    python -m sb3_mets.evaluate --algo lawnmower --episodes 20 --seed 1000

Episode i is seeded ``seed + i`` and the actions are the most likely: the same command gives the same figures.
It writes ``PREFIX.csv``, ``PREFIX_episodes.csv`` and ``PREFIX.json`` under the current folder, never beside
the model (docs/usage.md, "Flying and evaluating a model").
"""

from __future__ import annotations

import argparse
import os
import sys

from sb3_mets.cli import ArgumentParser, RunError, add_policy_arguments, policy_from_arguments

__all__ = ["build_parser", "default_prefix", "main"]


def default_prefix(algo: str, model_path: str | None, seed: int, env_kwargs: dict) -> str:
    """``evaluation/ALGO[_RUN]_seedS[_key value...]`` under the current folder: reading a model never writes
    beside it (a shipped ``trained_agents/`` stays as it was checked out). RUN: the model's run folder name."""
    suffix = "".join(f"_{k}{v}" for k, v in sorted(env_kwargs.items())).replace(" ", "").replace("/", "-")
    run = "" if model_path is None else f"_{os.path.basename(os.path.dirname(os.path.abspath(model_path)))}"
    return os.path.join("evaluation", f"{algo}{run}_seed{seed}{suffix}")


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="python -m sb3_mets.evaluate", description=__doc__.split("\n")[0])
    add_policy_arguments(parser, episodes=20)
    out = "path prefix of the CSV and JSON files (default: evaluation/ALGO_RUN_seedS[_env-kwargs] here)"
    parser.add_argument("--out", default=None, help=out)
    collisions = "also sort the collisions by what the UAV knew and did, and how sure the policy was of those moves"
    parser.add_argument("--collisions", action="store_true", help=collisions)
    return parser


def main(argv: list[str] | None = None) -> int:
    from sb3_mets.runs.evaluation.flights import fly
    from sb3_mets.runs.evaluation.stats import report_lines, write_evaluation

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        policy, env_kwargs, model_path = policy_from_arguments(parser, args)
        breakdown = None
        if args.collisions:  # the metrics and the breakdown from one flight of the PettingZoo env
            from sb3_mets.runs.evaluation.collisions import fly_counting_collisions

            results, breakdown = fly_counting_collisions(policy, env_kwargs, args.episodes, args.seed, not args.stochastic)
        else:
            results = fly(policy, env_kwargs, args.episodes, args.seed, not args.stochastic)
        prefix = args.out or default_prefix(args.algo, model_path, args.seed, args.env_kwargs)
        model = None if model_path is None else os.path.abspath(model_path)
        meta = {"algo": args.algo, "model": model, "env_kwargs": env_kwargs, "episodes": args.episodes}
        meta.update(seed=args.seed, deterministic=not args.stochastic)
        if breakdown is not None:
            meta["collision_breakdown"] = breakdown
        paths = write_evaluation(prefix, results, meta)
    except (RunError, ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(
        f"{args.algo} ({model_path or 'planner'}) on METS-v1, {args.episodes} episodes from seed {args.seed}, "
        f"{'stochastic' if args.stochastic else 'deterministic'}: mean ± std (95% CI half-width of the mean)"
    )
    print("\n".join(report_lines(results, episodes=False, ci=True)))
    if breakdown is not None:
        from sb3_mets.runs.evaluation.collisions import breakdown_lines

        print("\n".join(breakdown_lines(breakdown)))
    print("wrote " + ", ".join(paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
