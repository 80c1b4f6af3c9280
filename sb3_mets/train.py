"""Train an sb3_mets algorithm the RL-Zoo way.

    python -m sb3_mets.train --algo ets_mappo --env METS-v1 [-n 600000] [--seed 1] [-f logs] [-tb tb_logs]
        [--eval-freq 25000] [--eval-episodes 20] [--save-freq -1] [-i logs/.../METS-v1.zip]
        [--env-kwargs max_steps:60] [-params n_epochs:10] [-conf my.yml] [--device cpu] [-P] [--final-eval 20]

Every flag of rl_zoo3's ``train`` works (its parser is used as it is); budgets (``-n``, ``--eval-freq``,
``--save-freq``) count agent-steps, one per UAV (SPEC §6). Two flags are ours: ``--vec-env native|supersuit``
picks how the VecEnv is built (native by default; the Zoo's dummy/subproc do not apply), and
``--final-eval N`` flies the final model for N episodes after training (seeds 0..N-1, deterministic) and
prints their metrics; ``--resume RUN_FOLDER`` continues an interrupted run (below).

Nothing is lost on an interruption: Ctrl-C (SIGINT) or SIGTERM stops the training, saves the model (and, with
``--save-replay-buffer``, an off-policy learner's replay) in the run folder, prints how to resume and exits with
status 130. ``python -m sb3_mets.train --resume logs/ALGO/METS-v1_N`` then continues it in the same folder,
from the saved timestep count (so the learning-rate and exploration schedules go on where they stopped), with
the run's own ``config.yml`` and ``args.yml``, appending to its ``progress.csv``, ``monitor.csv`` and
``evaluations.npz``. (The episodes in flight at the interruption are restarted, and the random streams are new
ones: a resumed run is not bit-identical to an uninterrupted one.) Models and results are written atomically.
A run's ``config.yml`` is also a valid ``-conf`` file: ``-conf logs/ALGO/METS-v1_N/METS-v1/config.yml`` repeats
its hyperparameters.

Runs land in ``logs/ALGO/METS-v1_N/``: the final ``METS-v1.zip``, ``best_model.zip``, ``evaluations.npz``,
``monitor.csv``, ``progress.csv`` and ``METS-v1/config.yml``, ``args.yml``. Hyperparameters:
``zoo_configs/ALGO.yml``.
"""

from __future__ import annotations

import os
import signal
import sys

import yaml


def _flag_value(argv: list[str], *names: str) -> str | None:
    for i, a in enumerate(argv):
        for name in names:
            if a == name and i + 1 < len(argv):
                return argv[i + 1]
            if a.startswith(name + "="):
                return a.split("=", 1)[1]
    return None


def _pop_flag(argv: list[str], name: str, default: str) -> str:
    """Remove ``name VALUE`` (one of our own flags, which rl_zoo3's parser does not know) from ``argv``; its
    value, ``default`` when absent, or "" when the value is missing."""
    if name not in argv:
        return default
    i = argv.index(name)
    value = argv[i + 1] if i + 1 < len(argv) else ""
    del argv[i : i + 2]
    return value


def _resume_arguments(run: str) -> list[str]:
    """The command line that continues run folder ``run``: its args.yml, with its config.yml as -conf."""
    from sb3_mets.common.cli import CLIError
    from sb3_mets.common.run_files import read_run_yaml
    from sb3_mets.envs.registration import RETIRED_ENV_IDS

    for old, new in RETIRED_ENV_IDS.items():
        if os.path.isdir(os.path.join(run, old)):
            raise CLIError(
                f"--resume {run!r}: this run was trained on {old}, whose rules were retired; train a new run on {new}."
            )
    params = os.path.join(run, "METS-v1")
    for name in ("args.yml", "config.yml"):
        if not os.path.isfile(os.path.join(params, name)):
            raise CLIError(f"--resume {run!r}: no {name} in {params}; allowed: a run folder made by sb3_mets.train.")
    if not os.path.isfile(os.path.join(run, "METS-v1.zip")):
        raise CLIError(f"--resume {run!r}: no saved model METS-v1.zip in it to continue from.")
    args = read_run_yaml(os.path.join(params, "args.yml"))
    out = ["--algo", str(args["algo"]), "--env", "METS-v1", "-conf", os.path.join(params, "config.yml")]
    flags = {
        "n_timesteps": "-n",
        "seed": "--seed",
        "log_folder": "-f",
        "eval_freq": "--eval-freq",
        "eval_episodes": "--eval-episodes",
        "n_eval_envs": "--n-eval-envs",
        "save_freq": "--save-freq",
        "num_threads": "--num-threads",
        "device": "--device",
        "log_interval": "--log-interval",
        "verbose": "--verbose",
    }
    for key, flag in flags.items():
        if args.get(key) is not None:
            out += [flag, str(args[key])]
    if args.get("tensorboard_log"):
        out += ["-tb", str(args["tensorboard_log"])]
    if args.get("save_replay_buffer"):
        out.append("--save-replay-buffer")
    if args.get("vec_env"):
        out += ["--vec-env", str(args["vec_env"])]
    return out


def _check_writable(folder: str) -> None:
    """Fail before training, not after it, when the log folder cannot be written."""
    import tempfile

    from sb3_mets.common.cli import CLIError

    try:
        os.makedirs(folder, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write_test_"):
            pass
    except OSError as err:
        raise CLIError(f"cannot write to the log folder {folder!r} ({err.strerror}); give a writable one with -f.") from err


def _discard_empty_run(resume: str | None) -> None:
    """Remove the run folder this command made if it failed before saving any model (no empty runs left)."""
    import shutil

    from sb3_mets.exp_manager import METSExperimentManager

    manager = METSExperimentManager.last
    if resume is not None or manager is None or not os.path.isdir(manager.save_path):
        return
    if not any(name.endswith(".zip") for name in os.listdir(manager.save_path)):
        shutil.rmtree(manager.save_path, ignore_errors=True)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    import rl_zoo3.train as zoo_train
    from rl_zoo3.utils import ALGOS as ZOO_ALGOS

    import sb3_mets  # noqa: F401  (registers METS-v1)
    from sb3_mets.algos import ALGOS
    from sb3_mets.common.cli import CLIError
    from sb3_mets.envs import VEC_ENV_KINDS
    from sb3_mets.envs.registration import env_id_problem
    from sb3_mets.exp_manager import METSExperimentManager
    from sb3_mets.hpo import register_with_rl_zoo3

    argv = list(sys.argv[1:] if argv is None else argv)
    resume = None
    if "--resume" in argv:
        i = argv.index("--resume")
        resume = argv[i + 1] if i + 1 < len(argv) else ""
        try:
            argv = _resume_arguments(resume) + argv[:i] + argv[i + 2 :]
        except CLIError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    from sb3_mets.hpo import OPTIMIZE_METRICS

    vec_env = _pop_flag(argv, "--vec-env", "native")
    optimize_metric = _pop_flag(argv, "--optimize-metric", "episode_reward")
    final_eval = _pop_flag(argv, "--final-eval", "0")
    problem = None
    if vec_env not in VEC_ENV_KINDS:
        problem = f"--vec-env {vec_env!r} is invalid; allowed: {', '.join(VEC_ENV_KINDS)}."
    elif optimize_metric not in OPTIMIZE_METRICS:
        problem = f"--optimize-metric {optimize_metric!r} is invalid; allowed: {', '.join(OPTIMIZE_METRICS)}."
    elif not final_eval.isdigit():
        problem = "--final-eval takes a number of episodes >= 0."
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    final_eval = int(final_eval)
    if "-h" not in argv and "--help" not in argv:
        algo = _flag_value(argv, "--algo")
        if algo is None:
            argv = ["--algo", "ets_mappo", *argv]
        elif algo not in ALGOS:
            print(f"error: --algo {algo!r} is unknown; allowed: {', '.join(sorted(ALGOS))}.", file=sys.stderr)
            return 2
        env = _flag_value(argv, "--env")
        if env is None:
            argv = [*argv, "--env", "METS-v1"]
        elif env_id_problem(env) is not None:
            print(f"error: --env {env_id_problem(env)}", file=sys.stderr)
            return 2
        trained = _flag_value(argv, "-i", "--trained-agent")
        if trained is not None and not (trained.endswith(".zip") and os.path.isfile(trained)):
            print(f"error: -i {trained!r}: no such model file (a saved .zip is expected).", file=sys.stderr)
            return 2
    # the Zoo's parser and flow, with our algorithms and experiment manager
    ZOO_ALGOS.update(ALGOS)
    register_with_rl_zoo3()  # the search spaces, for -optimize and --trial-id
    zoo_train.ExperimentManager = METSExperimentManager
    METSExperimentManager.optimize_metric = optimize_metric
    METSExperimentManager.vec_env_kind = vec_env
    METSExperimentManager.resume_run = resume
    METSExperimentManager.last = None
    old_argv, old_sigterm = sys.argv, signal.getsignal(signal.SIGTERM)
    sys.argv = ["python -m sb3_mets.train", *argv]
    signal.signal(signal.SIGTERM, _raise_interrupt)  # SIGTERM stops the training as Ctrl-C does: saved, resumable
    try:
        if "-h" not in argv and "--help" not in argv:
            _check_writable(_flag_value(argv, "-f", "--log-folder") or "logs")
        zoo_train.train()
        manager = METSExperimentManager.last
        if manager is not None and manager.interrupted:
            print(
                f"\nTraining interrupted; the model is saved in {manager.save_path}. Resume it with:\n"
                f"  python -m sb3_mets.train --resume {manager.save_path}",
                file=sys.stderr,
            )
            return 130
        if final_eval and manager is not None:
            _final_evaluation(manager, final_eval)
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
    except (CLIError, ValueError, SyntaxError, NameError, yaml.YAMLError) as err:
        _discard_empty_run(resume)
        print(f"error: {err}", file=sys.stderr)
        return 2
    finally:
        sys.argv = old_argv
        signal.signal(signal.SIGTERM, old_sigterm)
        METSExperimentManager.resume_run = None
    return 0


def _final_evaluation(manager, episodes: int) -> None:
    from sb3_mets.common.evaluation import summarize
    from sb3_mets.enjoy import fly, load_policy

    path = os.path.join(manager.save_path, f"{manager.env_name}.zip")
    policy, env_kwargs = load_policy(manager.algo, path, {})
    results = fly(policy, env_kwargs, episodes, seed=0)
    print(f"\nfinal evaluation of {path}: {episodes} episodes (seeds 0..{episodes - 1}), deterministic, mean ± std")
    for key, (mean, std) in summarize(results).items():
        print(f"  {key:19s} {mean:9.3f} ± {std:.3f}")


if __name__ == "__main__":
    sys.exit(main())
