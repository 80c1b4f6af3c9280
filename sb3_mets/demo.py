"""The demo job: a planner's rollouts on METS-v1, their episode metrics (docs/environment.md, "Reward and metrics")
and a picture.

    python -m sb3_mets.demo --policy greedy_entropy --episodes 5 --seed 1 --out demo_output

Prints each episode's metrics and their mean ± std, writes ``metrics.csv`` and ``final_state.png`` (the last
step of the first episode, in the manner of the paper's Fig. 10) into ``--out``.
"""

from __future__ import annotations

import argparse
import os
import sys

from sb3_mets.cli import ArgumentParser, RunError, StoreDict
from sb3_mets.common.records.io import write_csv
from sb3_mets.envs import METRIC_KEYS
from sb3_mets.heuristics import PLANNERS
from sb3_mets.runs.evaluation.flights import fly, record_flight
from sb3_mets.runs.evaluation.policies import load_policy
from sb3_mets.runs.evaluation.stats import report_lines


def run(policy: str, episodes: int, seed: int, out: str, env_kwargs: dict) -> list[dict]:
    """Fly planner ``policy`` for ``episodes`` episodes (seeds ``seed + i``); the first one's last step goes
    to ``out/final_state.png``. Returns the episodes' metrics."""
    planner, kwargs = load_policy(policy, None, env_kwargs, seed=seed)
    results = fly(planner, kwargs, episodes, seed)
    if policy == "random":  # the picture is of the first episode: the random planner's stream from its start
        planner, kwargs = load_policy(policy, None, env_kwargs, seed=seed)
    record_flight(planner, kwargs, seed, picture=os.path.join(out, "final_state.png"), steps=())
    return results


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="python -m sb3_mets.demo", description=__doc__.split("\n")[0])
    parser.add_argument("--policy", choices=sorted(PLANNERS), default="greedy_entropy", help="planner to run")
    parser.add_argument("--episodes", type=int, default=5, help="episodes to run (each seeded seed + i)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the first episode")
    parser.add_argument("--out", default="demo_output", help="folder for metrics.csv and final_state.png")
    parser.add_argument("--env-kwargs", nargs="*", action=StoreDict, default={}, help="scenario values, key:value")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes} is invalid; allowed: an integer >= 1.")
    try:
        results = run(args.policy, args.episodes, args.seed, args.out, args.env_kwargs)
    except (ValueError, RunError) as err:  # an invalid scenario value: the config names it
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{args.policy} on METS-v1 over {args.episodes} episodes from seed {args.seed}:")
    print("\n".join(report_lines(results)))
    rows = [{"episode": i + 1, **r} for i, r in enumerate(results)]
    write_csv(os.path.join(args.out, "metrics.csv"), rows, ["episode", *METRIC_KEYS])
    print(f"\nwrote {os.path.join(args.out, 'metrics.csv')} and {os.path.join(args.out, 'final_state.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
