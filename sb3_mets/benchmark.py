"""Benchmarks: ``python -m sb3_mets.benchmark env|train|busy|latency|soak|grid|all [--json out.json]``.

``env``: random rollouts' agent-steps/s of the PettingZoo env and the VecEnvs, and their memory; ``train``:
``learn()``'s agent-steps/s of each ``--algo``; ``busy``: that beside another busy process; ``latency``: one
UAV's decision time (Fig. 11), SB3 and ONNX; ``soak``: memory over 10,000 episodes; ``grid``: the Ray grid's
wall time on 1 and 2 workers. Each figure is the median of ``--repeats`` runs, printed with the machine and
library versions (docs/usage.md, "Benchmarks"; the figures: docs/PERFORMANCE.md).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from sb3_mets.benchmarks.env import pin, run_env_benchmarks
from sb3_mets.benchmarks.grid import run_grid_benchmarks
from sb3_mets.benchmarks.latency import run_latency_benchmarks
from sb3_mets.benchmarks.measure import machine_info
from sb3_mets.benchmarks.soak import run_soak_benchmarks
from sb3_mets.benchmarks.train import run_busy_benchmarks, run_train_benchmarks
from sb3_mets.cli import ArgumentParser, StoreDict
from sb3_mets.runs.threads import TORCH_THREADS, set_torch_threads

BENCHMARKS = {
    "env": run_env_benchmarks,
    "train": run_train_benchmarks,
    "busy": run_busy_benchmarks,
    "latency": run_latency_benchmarks,
    "soak": run_soak_benchmarks,
    "grid": run_grid_benchmarks,
}
CORES = {"env": 1, "train": 2, "busy": 2, "latency": 1, "soak": 1, "grid": 2}


def build_parser() -> argparse.ArgumentParser:
    from sb3_mets.cli import algo_help

    parser = ArgumentParser(prog="python -m sb3_mets.benchmark", description=__doc__.split("\n")[0])
    parser.add_argument("which", choices=[*BENCHMARKS, "all"], help="what to measure")
    parser.add_argument("--json", default=None, help="also write the figures to this JSON file")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per figure (the median is reported)")
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum length of one timed run")
    parser.add_argument("--cores", type=int, default=None, help="CPU cores to pin to (default: 1 for env, 2 for train)")
    algos = algo_help("train: algorithms to time (default mappo ets_mappo)", False)
    parser.add_argument("--algo", nargs="*", default=None, help=algos)
    parser.add_argument("--episodes", type=int, default=10_000, help="soak: episodes to run")
    threads = f"torch threads (default {TORCH_THREADS}, as train's; 0 or -1: torch's default; busy sets its own)"
    parser.add_argument("--num-threads", type=int, default=TORCH_THREADS, help=threads)
    parser.add_argument("--env-kwargs", nargs="*", action=StoreDict, default={}, help="scenario values, key:value")
    params = "train: hyperparameters over each zoo config, key:value (as train's -params), e.g. critic_epochs:2"
    parser.add_argument("-params", "--hyperparams", nargs="+", action=StoreDict, default={}, help=params)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes} is invalid; allowed: an integer >= 1.")
    if args.repeats < 1 or args.seconds <= 0 or (args.cores is not None and args.cores < 1):
        parser.error("--repeats and --cores must be >= 1 and --seconds > 0.")
    from sb3_mets.algos import ALGOS

    for algo in args.algo or []:
        if algo not in ALGOS:
            parser.error(f"--algo {algo!r} is unknown; allowed: {', '.join(sorted(ALGOS))}.")
    info = machine_info()
    print(f"machine: {info['cpu_count']} cores ({info['processor']})")
    print("versions: " + ", ".join(f"{k} {v}" for k, v in info.items() if k not in ("cpu_count", "processor")))
    print(f"scenario: METS-v1 {args.env_kwargs or '(defaults)'}; median of {args.repeats} runs\n")
    if args.hyperparams:
        print(f"hyperparameters over the zoo configs: {args.hyperparams}")
    rows: list[dict[str, Any]] = []
    pins = {}
    for name, bench in BENCHMARKS.items():
        if args.which == name or (args.which == "all" and name not in ("grid", "busy")):  # asked by name: grid
            # needs ray, busy loads the machine on purpose
            cores = args.cores or CORES[name]
            pins[name] = pin(cores)
            threads = set_torch_threads(args.num_threads)
            print(f"[{name}] {pins[name]}, {threads} torch thread(s)")
            if name == "train" and (args.algo or args.hyperparams):
                algos = tuple(args.algo or ("mappo", "ets_mappo"))
                rows += run_train_benchmarks(args.env_kwargs, args.seconds, args.repeats, algos, args.hyperparams)
            elif name == "soak":
                rows += run_soak_benchmarks(args.env_kwargs, args.seconds, args.repeats, args.episodes)
            else:
                rows += bench(args.env_kwargs, args.seconds, args.repeats)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": info, "pinned": pins, "env_kwargs": args.env_kwargs, "results": rows}, f, indent=2)
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
