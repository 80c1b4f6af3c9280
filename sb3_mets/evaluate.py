"""Evaluate a saved model (or a planner) on METS-v1: the metrics of the paper's Table 2, as CSV and JSON.

    python -m sb3_mets.evaluate --algo ets_mappo -f logs [--exp-id N | --model path.zip] [--load-best]
        [--episodes 20] [--seed 0] [--env-kwargs max_steps:100 n_targets:15] [--out PREFIX] [--stochastic]
    python -m sb3_mets.evaluate --algo lawnmower --episodes 20 --seed 1000

Prints the mean ± std over the episodes of episode reward, coverage rate, collisions, first searches,
searches again (Table 2), false alarms, the repeat ratio and the episode length, and writes
``PREFIX.csv`` (one row per metric: mean, std, and the 95% half-width of the mean), ``PREFIX_episodes.csv``
(one row per episode) and ``PREFIX.json`` (all of it, with the scenario and the model). ``PREFIX``
defaults to ``<run folder>/evaluation_seed<S>`` for a model and ``evaluation/<algo>_seed<S>`` for a
planner (with the ``--env-kwargs`` appended). Episode i is seeded ``seed + i`` and actions are the most
likely ones: the same command gives the same figures.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any

import numpy as np

from sb3_mets.common.cli import CLIError
from sb3_mets.common.evaluation import mean_ci
from sb3_mets.envs import METRIC_KEYS

__all__ = ["evaluate", "summary_rows", "write_evaluation", "main"]

SUMMARY_FIELDS = ["metric", "mean", "std", "ci95", "episodes"]


def evaluate(policy: Any, env_kwargs: dict, episodes: int, seed: int, deterministic: bool = True) -> list[dict]:
    """The metrics of ``episodes`` episodes (seeds ``seed + i``) flown by ``policy`` (a model or planner)."""
    from sb3_mets.enjoy import fly

    return [{k: float(r[k]) for k in METRIC_KEYS} for r in fly(policy, env_kwargs, episodes, seed, deterministic)]


def summary_rows(results: list[dict]) -> list[dict[str, Any]]:
    rows = []
    for k in METRIC_KEYS:
        mean, std, ci = mean_ci([r[k] for r in results])
        rows.append({"metric": k, "mean": mean, "std": std, "ci95": ci, "episodes": len(results)})
    return rows


def write_evaluation(prefix: str, results: list[dict], meta: dict[str, Any]) -> list[str]:
    """Write ``prefix``.csv, ``prefix``_episodes.csv and ``prefix``.json (atomically); returns their paths."""
    from sb3_mets.common.io import write_csv, write_json

    summary = summary_rows(results)
    paths = [f"{prefix}.csv", f"{prefix}_episodes.csv", f"{prefix}.json"]
    write_csv(paths[0], summary, SUMMARY_FIELDS)
    episodes = [{"episode": i, "seed": meta["seed"] + i, **r} for i, r in enumerate(results)]
    write_csv(paths[1], episodes, ["episode", "seed", *METRIC_KEYS])
    data = {**meta, "summary": {r["metric"]: {k: r[k] for k in ("mean", "std", "ci95")} for r in summary}}
    data["per_episode"] = episodes
    write_json(paths[2], _json_safe(data))
    return paths


def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (np.floating, np.integer)):
        return _json_safe(x.item())
    return x


def default_prefix(algo: str, model_path: str | None, seed: int, env_kwargs: dict) -> str:
    suffix = "".join(f"_{k}{v}" for k, v in sorted(env_kwargs.items())).replace(" ", "").replace("/", "-")
    if model_path is None:
        return os.path.join("evaluation", f"{algo}_seed{seed}{suffix}")
    return os.path.join(os.path.dirname(os.path.abspath(model_path)), f"evaluation_seed{seed}{suffix}")


def main(argv: list[str] | None = None) -> int:
    from sb3_mets.enjoy import add_policy_arguments, policy_from_arguments

    parser = argparse.ArgumentParser(prog="python -m sb3_mets.evaluate", description=__doc__.split("\n")[0])
    add_policy_arguments(parser, episodes=20)
    parser.add_argument("--out", default=None, help="path prefix of the CSV and JSON files (see above)")
    args = parser.parse_args(argv)
    try:
        policy, env_kwargs, model_path = policy_from_arguments(parser, args)
        results = evaluate(policy, env_kwargs, args.episodes, args.seed, not args.stochastic)
        prefix = args.out or default_prefix(args.algo, model_path, args.seed, args.env_kwargs)
        meta = {
            "algo": args.algo,
            "model": None if model_path is None else os.path.abspath(model_path),
            "env_kwargs": env_kwargs,
            "episodes": args.episodes,
            "seed": args.seed,
            "deterministic": not args.stochastic,
        }
        paths = write_evaluation(prefix, results, meta)
    except (CLIError, ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(
        f"{args.algo} ({model_path or 'planner'}) on METS-v1, {args.episodes} episodes from seed {args.seed}, "
        f"{'stochastic' if args.stochastic else 'deterministic'}: mean ± std (95% CI half-width of the mean)"
    )
    for row in summary_rows(results):
        print(f"  {row['metric']:19s} {row['mean']:9.3f} ± {row['std']:7.3f}   (± {row['ci95']:.3f})")
    print("wrote " + ", ".join(paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
