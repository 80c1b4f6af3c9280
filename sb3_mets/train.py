"""Train an sb3_mets algorithm the RL-Zoo way (docs/usage.md, "Training" and "Stopping and resuming").

    python -m sb3_mets.train --algo ets_mappo --env METS-v1 [-n 600000] [--seed 1] [-f logs] [-tb tb_logs]
        [--eval-freq 25000] [--eval-episodes 20] [--save-freq -1] [-i logs/.../METS-v1.zip]
        [--env-kwargs max_steps:60] [-params n_epochs:10] [-conf my.yml] [--device cpu] [-P] [--final-eval 20]
    python -m sb3_mets.train --resume logs/ALGO/METS-v1_N

rl_zoo3's ``train()`` over the sb3_mets algorithms: its flags (names and defaults; not its Weights & Biases
ones) and its log layout, budgets in agent-steps. Ours: ``--vec-env``, ``--final-eval N``, ``--optimize-metric``
and ``--resume``. Ctrl-C or SIGTERM saves the model and prints the command that resumes it (exit status 130).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import zipfile

import yaml

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """rl_zoo3's training flags (``rl_zoo3/train.py``, which builds its parser inside ``train()``, so it cannot be
    reused) with the same names and defaults, then ours. ``--algo``, ``--env``, ``--vec-env`` and
    ``--optimize-metric`` are checked by :func:`main` (clear messages naming what is allowed) instead of argparse
    ``choices``; their help lists the allowed values (the algorithms from ``sb3_mets.algos``)."""
    from sb3_mets.cli import TORCH_THREADS, ArgumentParser, StoreDict, algo_help, env_help  # rl_zoo3's StoreDict eval()s
    from sb3_mets.envs.vec_env import VEC_ENV_KINDS
    from sb3_mets.hpo import OPTIMIZE_METRICS

    p = ArgumentParser(prog="python -m sb3_mets.train", description=__doc__.split("\n")[0])
    p.add_argument("--algo", default=None, help=algo_help("algorithm to train (required unless resuming a run)", False))
    p.add_argument("--env", default="METS-v1", help=env_help())
    p.add_argument("-tb", "--tensorboard-log", default="", help="Tensorboard log dir")
    p.add_argument("-i", "--trained-agent", default="", help="Path to a pretrained agent to continue training")
    # rl_zoo3's HER-only flag: accepted so that its command lines run, not offered (no sb3_mets learner uses HER)
    p.add_argument("--truncate-last-trajectory", default=True, type=bool, help=argparse.SUPPRESS)
    p.add_argument("-n", "--n-timesteps", default=-1, type=_budget, help="budget in agent-steps (default: the config's)")
    threads = f"PyTorch threads (default {TORCH_THREADS}: more spin on a busy machine; 0 or -1: one per core)"
    p.add_argument("--num-threads", default=TORCH_THREADS, type=int, help=threads)
    p.add_argument("--log-interval", default=-1, type=int, help="Override log interval (-1: no change, -2: no logging)")
    p.add_argument("--eval-freq", default=25000, type=int, help="Evaluate every n agent-steps (negative: never)")
    p.add_argument("--optimization-log-path", type=str, help="Folder for each trial's evaluations and best model")
    p.add_argument("--eval-episodes", default=5, type=int, help="Number of team episodes per evaluation")
    p.add_argument("--n-eval-envs", default=1, type=int, help="Number of env copies for evaluation")
    p.add_argument("--save-freq", default=-1, type=int, help="Save the model every n agent-steps (negative: never)")
    p.add_argument("--save-replay-buffer", action="store_true", default=False, help="Save the replay buffer too")
    p.add_argument("-f", "--log-folder", default="logs", help="Log folder")
    p.add_argument("--seed", default=-1, type=int, help="Random generator seed")
    p.add_argument("--device", default="auto", help="PyTorch device to be use (ex: cpu, cuda...)")
    p.add_argument("--n-trials", default=500, type=int, help="Number of trials for this optimization worker")
    p.add_argument("--max-total-trials", default=None, type=int, help="Number of trials over all workers")
    p.add_argument("-optimize", "--optimize-hyperparameters", action="store_true", default=False, help="Hyperparameter search")
    p.add_argument("--no-optim-plots", action="store_true", default=False, help="Disable optimization plots")
    p.add_argument("--n-jobs", default=1, type=int, help="Number of parallel jobs when optimizing hyperparameters")
    p.add_argument("--sampler", default="tpe", choices=["random", "tpe", "auto"], help="Optuna sampler")
    p.add_argument("--pruner", default="median", choices=["halving", "median", "none"], help="Optuna pruner")
    p.add_argument("--n-startup-trials", default=10, type=int, help="Number of trials before using optuna sampler")
    p.add_argument("--n-evaluations", default=None, type=int, help="Evaluations per trial (for pruning)")
    p.add_argument("--storage", default=None, type=str, help="Optuna storage: a journal *.log, sqlite:///, postgresql://")
    p.add_argument("--study-name", default=None, type=str, help="Study name for distributed optimization")
    p.add_argument("--trial-id", type=int, help="Trial id to load for a Optuna storage.")
    p.add_argument("--verbose", default=1, type=int, help="Verbose mode (0: no output, 1: INFO)")
    p.add_argument("--gym-packages", type=str, nargs="+", default=[], help="Additional Gym environment modules to import")
    p.add_argument("--env-kwargs", type=str, nargs="+", action=StoreDict, help="Env keyword arguments (update the YAML's)")
    p.add_argument("--eval-env-kwargs", type=str, nargs="+", action=StoreDict, help="Env keyword arguments for evaluation")
    p.add_argument("-params", "--hyperparams", type=str, nargs="+", action=StoreDict, help="Overwrite hyperparameters")
    p.add_argument("-conf", "--conf-file", type=str, default=None, help="Custom yaml file of hyperparameters")
    p.add_argument("-uuid", "--uuid", action="store_true", default=False, help="Ensure that the run has a unique ID")
    p.add_argument("-P", "--progress", action="store_true", default=False, help="a progress bar (default in a terminal)")
    ours = p.add_argument_group("sb3_mets")
    ours.add_argument("--vec-env", default="native", help=f"how the VecEnv is built; allowed: {', '.join(VEC_ENV_KINDS)}")
    ours.add_argument("--final-eval", default="0", help="fly the final model for N episodes and print their metrics")
    metric = f"what an Optuna trial maximizes; allowed: {', '.join(OPTIMIZE_METRICS)}"
    ours.add_argument("--optimize-metric", default="episode_reward", help=metric)
    ours.add_argument("--resume", default=None, metavar="RUN_FOLDER", help="continue an interrupted run")
    return p


#: our flags (the rest is rl_zoo3's and is recorded in args.yml as rl_zoo3 does, with vec_env)
_OWN_FLAGS = ("final_eval", "optimize_metric", "resume")


def _problem(args: argparse.Namespace) -> str | None:
    """The first invalid flag value, as a message naming what is allowed; None when all are valid."""
    from sb3_mets.algos import ALGOS
    from sb3_mets.envs import VEC_ENV_KINDS
    from sb3_mets.envs.registration import env_id_problem
    from sb3_mets.hpo import OPTIMIZE_METRICS

    trained = args.trained_agent
    if args.vec_env not in VEC_ENV_KINDS:
        return f"--vec-env {args.vec_env!r} is invalid; allowed: {', '.join(VEC_ENV_KINDS)}."
    if args.optimize_metric not in OPTIMIZE_METRICS:
        return f"--optimize-metric {args.optimize_metric!r} is invalid; allowed: {', '.join(OPTIMIZE_METRICS)}."
    if not args.final_eval.isdigit():
        return "--final-eval takes a number of episodes >= 0."
    if args.algo not in ALGOS:
        return f"--algo {args.algo!r} is unknown; allowed: {', '.join(sorted(ALGOS))}."
    if env_id_problem(args.env) is not None:
        return f"--env {env_id_problem(args.env)}"
    if trained and not (trained.endswith(".zip") and os.path.isfile(trained)):
        return f"-i {trained!r}: no such model file (a saved .zip is expected)."
    if trained and not zipfile.is_zipfile(trained):
        return f"-i {trained} is not a saved model (no zip file); allowed: a .zip written by a training."
    return None


def _budget(text: str) -> int:
    """``-n``: a positive integer (rl_zoo3 would read any value <= 0 as "the config's budget", silently)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; allowed: a positive integer of agent-steps")
    return value


def _experiment_manager(args: argparse.Namespace, optimize_metric: str, resume: str | None):
    """rl_zoo3's ``train()`` from its parsed flags up to the experiment manager (ours): the gym packages imported,
    a seed drawn when none is given, torch's threads set, and the manager made from the flags."""
    import numpy as np
    from stable_baselines3.common.utils import set_random_seed

    from sb3_mets.cli import set_torch_threads
    from sb3_mets.exp_manager import METSExperimentManager

    for module in args.gym_packages:
        importlib.import_module(module)
    if args.seed < 0:
        args.seed = np.random.randint(2**32 - 1, dtype="int64").item()
    set_random_seed(args.seed)
    set_torch_threads(args.num_threads)
    print("=" * 10, args.env, "=" * 10)
    print(f"Seed: {args.seed}")
    return METSExperimentManager.from_args(args, vec_env_kind=args.vec_env, resume_run=resume, optimize_metric=optimize_metric)


def _no_algorithm(parser: argparse.ArgumentParser) -> int:
    """``train`` without ``--algo``: its usage and the algorithms, not an hour of the default one."""
    from sb3_mets.algos import ALGOS

    parser.print_usage(sys.stderr)
    print(
        f"{parser.prog}: error: --algo is required (or --resume RUN_FOLDER); allowed: {', '.join(ALGOS)}.\n"
        f"  e.g. {parser.prog} --algo ets_mappo -n 600000   (see: {parser.prog} --help)",
        file=sys.stderr,
    )
    return 2


def main(argv: list[str] | None = None) -> int:
    import sb3_mets  # noqa: F401  (registers METS-v1)
    from sb3_mets.runs.errors import RunError
    from sb3_mets.runs.evaluation.flights import final_evaluation
    from sb3_mets.runs.folders.layout import check_writable, discard_empty_run
    from sb3_mets.runs.folders.resume import resume_arguments, resume_command
    from sb3_mets.runs.training.session import stops

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    resume = args.resume
    if resume is not None:  # the run's own flags first; those given here come after, and win
        try:
            args = parser.parse_args(resume_arguments(resume) + argv)
        except RunError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    if args.algo is None:
        return _no_algorithm(parser)
    problem = _problem(args)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    final_eval, optimize_metric = int(args.final_eval), args.optimize_metric
    for name in _OWN_FLAGS:
        delattr(args, name)
    manager = None
    with stops() as stopped:  # Ctrl-C and SIGTERM stop the training; the model is saved all the same
        try:
            check_writable(args.log_folder)
            manager = _experiment_manager(args, optimize_metric, resume)
            # rl_zoo3's train(): set up, then train and save, or search
            results = manager.setup_experiment()
            if results is None:
                manager.hyperparameters_optimization()
                return 0
            model, _ = results
            manager.learn(model)
            manager.save_trained_model(model)
            if stopped:
                print(
                    f"\nTraining interrupted; the model is saved in {manager.save_path}. Resume it with:\n"
                    f"  {resume_command(manager.save_path)}",
                    file=sys.stderr,
                )
                return 130
            if final_eval:
                model_path = os.path.join(manager.save_path, f"{manager.env_name}.zip")
                print("\n".join(final_evaluation(manager.algo, model_path, final_eval)))
        except KeyboardInterrupt:  # before training started (or while saving): nothing half-written is left
            print("\ninterrupted before the training started or while saving; nothing to resume.", file=sys.stderr)
            return 130
        except OSError as err:
            print(
                f"error: could not write {err.filename or 'a file'}: {err.strerror or err}. The files written before "
                "are intact (every write goes to a temporary file first).",
                file=sys.stderr,
            )
            return 2
        except (RunError, yaml.YAMLError) as err:  # the user's flags, values and files; anything else is a bug
            if resume is None and manager is not None:
                discard_empty_run(manager.save_path)
            print(f"error: {err}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
