"""The demo job: a planner's rollouts on METS-v0, the episode metrics of SPEC §4, and a picture.

    python -m sb3_mets.demo --policy greedy_entropy --episodes 5 --seed 1 --out demo_output

Prints each episode's metrics and their mean ± std, writes ``metrics.csv`` and ``final_state.png`` (the last
step of the first episode, in the manner of the paper's Fig. 10) into ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys

import numpy as np

from sb3_mets.common.cli import StoreDict
from sb3_mets.envs import METRIC_KEYS, parallel_env
from sb3_mets.heuristics import PLANNERS


def run(policy: str, episodes: int, seed: int, out: str, env_kwargs: dict) -> list[dict]:
    env = parallel_env(render_mode="rgb_array", **env_kwargs)
    planner = PLANNERS[policy](env, seed=seed) if policy == "random" else PLANNERS[policy](env)
    results = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        while env.agents:
            obs, _, _, _, infos = env.step(planner.act_dict(obs))
        metrics = infos[env.possible_agents[0]]
        results.append(metrics)
        print(f"episode {ep + 1:3d}  " + "  ".join(f"{k} {_fmt(metrics[k])}" for k in METRIC_KEYS), flush=True)
        if ep == 0:
            import matplotlib.image

            os.makedirs(out, exist_ok=True)
            matplotlib.image.imsave(os.path.join(out, "final_state.png"), env.render())
    env.close()
    return results


def _fmt(v) -> str:
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_mets.demo", description=__doc__.split("\n")[0])
    parser.add_argument("--policy", choices=sorted(PLANNERS), default="greedy_entropy", help="planner to run")
    parser.add_argument("--episodes", type=int, default=5, help="episodes to run (each seeded seed + i)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the first episode")
    parser.add_argument("--out", default="demo_output", help="folder for metrics.csv and final_state.png")
    parser.add_argument("--env-kwargs", nargs="*", action=StoreDict, default={}, help="scenario values, key:value")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes} is invalid; allowed: an integer >= 1.")
    try:
        results = run(args.policy, args.episodes, args.seed, args.out, args.env_kwargs)
    except ValueError as err:  # an invalid scenario value: the config names it
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"\n{args.policy} on METS-v0 over {args.episodes} episodes (mean ± std):")
    for k in METRIC_KEYS:
        values = np.array([r[k] for r in results], dtype=np.float64)
        print(f"  {k:15s} {values.mean():9.3f} ± {values.std():.3f}")
    with open(os.path.join(args.out, "metrics.csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["episode", *METRIC_KEYS])
        writer.writeheader()
        for i, r in enumerate(results):
            writer.writerow({"episode": i + 1, **r})
    print(f"\nwrote {os.path.join(args.out, 'metrics.csv')} and {os.path.join(args.out, 'final_state.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
