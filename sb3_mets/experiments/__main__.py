"""Run the paper's protocol (docs/usage.md, "Reproducing the paper"; docs/scaling.md for Ray), or the
generalization protocol (docs/usage.md, "Generalization beyond the paper").

    python -m sb3_mets.experiments paper [--budget 6000000] [--seeds 1 2 3] [--algos ...] [--planners ...]
        [--out experiments/paper] [--episodes 20] [--eval-seed 1000] [--workers 1] [--eval-freq N]
        [--no-train] [-params key:value ...] [--ray-address auto|HOST:PORT|local]

    python -m sb3_mets.experiments generalize [--budget 3000000] [--seeds 1 2 3] [--out trained_agents] [--no-train]

``paper`` trains every algorithm with every seed, tests the models, and writes ``OUT/tables``, ``OUT/figures`` and
``OUT/report.md``; ``generalize`` trains ego_mappo and flies it, the planners and the paper's learners finished in
OUT on a grid of scenarios (``OUT/tables/generalize_*``). Run either again to resume; ``--no-train`` makes the
tables from the finished trainings.
"""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    from sb3_mets.cli import ArgumentParser, algo_help
    from sb3_mets.experiments.jobs import TEST_EPISODES, TEST_SEED
    from sb3_mets.experiments.paper import DEFAULT_ALGOS, PLANNER_ORDER
    from sb3_mets.heuristics import PLANNERS

    parser = ArgumentParser(prog="python -m sb3_mets.experiments", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("paper", help='the paper\'s protocol (docs/environment.md, "Protocol")')
    p.add_argument("--budget", type=int, default=6_000_000, help="agent-steps per training (default: the paper's)")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="training seeds (the first: the test models)")
    algos = algo_help("algorithms to train", False) + f"; default: the paper's learners ({' '.join(DEFAULT_ALGOS)}), "
    p.add_argument("--algos", nargs="+", default=None, help=algos + "with those already trained into OUT as extra rows")
    planners = f"planners as extra rows; allowed: {', '.join(PLANNERS)}"
    p.add_argument("--planners", nargs="*", default=PLANNER_ORDER, help=planners)
    p.add_argument("--out", default="experiments/paper", help="output folder")
    p.add_argument("--episodes", type=int, default=TEST_EPISODES, help="test episodes per model and scenario")
    p.add_argument("--eval-seed", type=int, default=TEST_SEED, help="seed of the first test episode")
    p.add_argument("--workers", type=int, default=1, help="trainings at once")
    p.add_argument("--eval-freq", type=int, default=None, help="agent-steps between evaluations in training")
    p.add_argument("--eval-episodes", type=int, default=5, help="episodes per evaluation in training")
    p.add_argument("--latency-calls", type=int, default=300, help="decisions timed per case (Fig. 11)")
    p.add_argument("--ray-address", default=None, help="run every training and evaluation as a Ray task: auto|HOST:PORT|local")
    p.add_argument("--ray-cpus", type=float, default=1.0, help="CPUs per Ray task")
    p.add_argument("--ray-gpus", type=float, default=0.0, help="GPUs per Ray task")
    p.add_argument("--retries", type=int, default=2, help="retries of a failed Ray task")
    no_train = "start or resume no training: tables and figures from the trainings already finished"
    p.add_argument("--no-train", action="store_true", help=no_train)
    p.add_argument("-params", "--hyperparams", nargs="*", default=[], help="hyperparameters for every training")
    g = sub.add_parser("generalize", help="ego_mappo trained, every learner and planner flown on a grid of scenarios")
    g.add_argument("--budget", type=int, default=None, help="agent-steps per training of ego_mappo (default: its config's)")
    g.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="training seeds")
    g.add_argument("--planners", nargs="*", default=None, help=f"planners flown; allowed: {', '.join(PLANNERS)}")
    g.add_argument("--out", default="experiments/generalize", help="output folder (trained_agents: beside the paper's)")
    g.add_argument("--episodes", type=int, default=TEST_EPISODES, help="test episodes per model and cell")
    g.add_argument("--eval-seed", type=int, default=TEST_SEED, help="seed of the first test episode")
    g.add_argument("--workers", type=int, default=1, help="trainings at once")
    g.add_argument("--eval-freq", type=int, default=None, help="agent-steps between evaluations in training")
    g.add_argument("--eval-episodes", type=int, default=5, help="episodes per evaluation in training")
    g.add_argument("--latency-calls", type=int, default=300, help="decisions timed per case (Fig. 11, the trained model)")
    g.add_argument("--no-train", action="store_true", help=no_train)
    g.add_argument("-params", "--hyperparams", nargs="*", default=[], help="hyperparameters for every training")
    return parser


_SAME_NAMES = ("budget", "seeds", "algos", "planners", "episodes", "eval_seed", "workers", "eval_freq", "eval_episodes")
_SAME_NAMES += ("latency_calls", "ray_address", "ray_cpus", "ray_gpus", "retries")


def main(argv: list[str] | None = None) -> int:
    from sb3_mets.cli import TORCH_THREADS, RunError, set_torch_threads
    from sb3_mets.experiments.jobs import Interrupted
    from sb3_mets.experiments.paper import run_paper

    parser = build_parser()
    args = parser.parse_args(argv)
    set_torch_threads(TORCH_THREADS)  # the evaluations run in this process; each training is a subprocess
    try:
        if args.command == "generalize":
            from sb3_mets.experiments.generalize import run_generalize

            names = ("budget", "seeds", "planners", "episodes", "eval_seed", "workers", "eval_freq", "eval_episodes")
            names += ("latency_calls",)
            same = {k: getattr(args, k) for k in names}
            result = run_generalize(args.out, **same, params=args.hyperparams, train=not args.no_train)
            return 1 if result["failures"] else 0
        same = {k: getattr(args, k) for k in _SAME_NAMES}  # the flags named as run_paper's parameters
        result = run_paper(args.out, **same, params=args.hyperparams, train=not args.no_train)
    except RunError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except Interrupted as err:
        print(f"{err}.", file=sys.stderr)
        return 130
    except ImportError as err:
        print(
            f"error: {err.name} is missing; --ray-address needs the ray extra: pip install 'sb3_mets[ray]'.", file=sys.stderr
        )
        return 2
    return 1 if result["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
