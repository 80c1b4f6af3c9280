"""Command-line helpers shared by the ``python -m sb3_mets.<tool>`` entry points."""

from __future__ import annotations

import argparse
from typing import NoReturn

from sb3_mets.runs.errors import RunError
from sb3_mets.runs.folders.resume import shorter_path
from sb3_mets.runs.folders.values import parse_env_kwargs, parse_policy_kwargs
from sb3_mets.runs.threads import TORCH_THREADS, set_torch_threads

__all__ = [
    "ArgumentParser",
    "TORCH_THREADS",
    "set_torch_threads",
    "shorter_path",
    "StoreDict",
    "parse_env_kwargs",
    "parse_policy_kwargs",
    "CLIError",
    "RunError",
    "add_policy_arguments",
    "algo_help",
    "env_help",
    "policy_from_arguments",
]


class CLIError(RunError):
    """An expected user error in a command line: the CLI prints its message (no traceback) and exits non-zero,
    as it does for the runs library's :class:`~sb3_mets.runs.errors.RunError`."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser whose errors are one line and a pointer to ``--help`` (not the whole usage block)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n(see: {self.prog} --help)\n")


class StoreDict(argparse.Action):
    """argparse action that turns ``key:value`` items into a dict (as the RL Zoo's ``StoreDict``)."""

    def __call__(self, parser, namespace, values, option_string=None):
        try:
            setattr(namespace, self.dest, parse_env_kwargs(values))
        except RunError as err:
            parser.error(str(err))


def algo_help(what: str, planners: bool) -> str:
    """``--algo`` help naming the registered algorithms (``sb3_mets.algos``), and the planners if they are taken."""
    from sb3_mets.algos import ALGOS, PLANNERS

    text = f"{what}; allowed: {', '.join(ALGOS)}"
    return text + (f", or a planner: {', '.join(PLANNERS)}" if planners else "")


def env_help() -> str:
    from sb3_mets.envs.registration import ENV_IDS

    return f"env id: {', '.join(ENV_IDS)}"


def add_policy_arguments(parser: argparse.ArgumentParser, episodes: int | None, planners: bool = True) -> None:
    """The flags that pick a model (or, with ``planners``, a planner) and, unless ``episodes`` is None, the episodes
    to fly (``--episodes``, default ``episodes``, ``--seed``, ``--stochastic``): ``enjoy``, ``evaluate`` and ``export``."""
    parser.add_argument("--algo", default="ets_mappo", help=algo_help("algorithm of the model", planners))
    parser.add_argument("--env", default="METS-v1", help=env_help())
    parser.add_argument("-f", "--folder", default="logs", help="log folder of the runs")
    parser.add_argument("--exp-id", type=int, default=0, help="run number (0: the latest)")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--load-best", action="store_true", help="load best_model.zip instead of the final model")
    checkpoint = "load the checkpoint saved after N agent-steps (rl_model_N_steps.zip, from --save-freq)"
    which.add_argument("--load-checkpoint", type=int, metavar="N", help=checkpoint)
    which.add_argument("--load-last-checkpoint", action="store_true", help="load the checkpoint with the most agent-steps")
    parser.add_argument("--model", default=None, help="a model .zip (instead of -f/--exp-id)")
    if episodes is not None:
        parser.add_argument("--episodes", type=int, default=episodes, help="episodes to fly")
        parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (episode i: seed + i)")
        parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the most likely")
    parser.add_argument("--env-kwargs", nargs="*", action=StoreDict, default={}, help="scenario values, key:value")


def policy_from_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace):
    """(policy, env kwargs, model path or None) for parsed :func:`add_policy_arguments` flags; raises CLIError."""
    from sb3_mets.algos import ALGOS, PLANNERS
    from sb3_mets.envs.registration import env_id_problem
    from sb3_mets.runs.evaluation.policies import load_policy
    from sb3_mets.runs.folders.layout import find_model

    if args.algo not in ALGOS and args.algo not in PLANNERS:
        raise CLIError(f"--algo {args.algo!r} is unknown; allowed: {', '.join(sorted([*ALGOS, *PLANNERS]))}.")
    problem = env_id_problem(args.env)
    if problem is not None:
        parser.error(f"--env {problem}")
    if getattr(args, "episodes", 1) < 1:
        parser.error(f"--episodes {args.episodes} is invalid; allowed: an integer >= 1.")
    model_path = args.model
    if args.algo not in PLANNERS and model_path is None:
        checkpoints = {"checkpoint": args.load_checkpoint, "last_checkpoint": args.load_last_checkpoint}
        model_path = find_model(args.algo, args.folder, args.env, args.exp_id, args.load_best, **checkpoints)
    policy, env_kwargs = load_policy(args.algo, model_path, args.env_kwargs, seed=getattr(args, "seed", 0))
    return policy, env_kwargs, model_path
