"""Train an sb3_mets algorithm the RL-Zoo way.

    python -m sb3_mets.train --algo ets_mappo --env METS-v0 [-n 600000] [--seed 1] [-f logs] [-tb tb_logs]
        [--eval-freq 25000] [--eval-episodes 20] [--save-freq -1] [-i logs/.../METS-v0.zip]
        [--env-kwargs max_steps:60] [-params n_epochs:10] [-conf my.yml] [--device cpu] [-P] [--final-eval 20]

Every flag of rl_zoo3's ``train`` works (its parser is used as it is); budgets (``-n``, ``--eval-freq``,
``--save-freq``) count agent-steps, one per UAV (SPEC §6). Two flags are ours: ``--vec-env native|supersuit``
picks how the VecEnv is built (native by default; the Zoo's dummy/subproc do not apply), and
``--final-eval N`` flies the final model for N episodes after training (seeds 0..N-1, deterministic) and
prints their metrics.

Runs land in ``logs/ALGO/METS-v0_N/``: the final ``METS-v0.zip``, ``best_model.zip``, ``evaluations.npz``,
``monitor.csv``, ``progress.csv`` and ``METS-v0/config.yml``, ``args.yml``. Hyperparameters:
``zoo_configs/ALGO.yml``.
"""

from __future__ import annotations

import os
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


def main(argv: list[str] | None = None) -> int:
    import rl_zoo3.train as zoo_train
    from rl_zoo3.utils import ALGOS as ZOO_ALGOS

    import sb3_mets  # noqa: F401  (registers METS-v0)
    from sb3_mets.algos import ALGOS
    from sb3_mets.common.cli import CLIError
    from sb3_mets.envs import VEC_ENV_KINDS
    from sb3_mets.exp_manager import METSExperimentManager

    argv = list(sys.argv[1:] if argv is None else argv)
    vec_env = "native"
    if "--vec-env" in argv:
        i = argv.index("--vec-env")
        vec_env = argv[i + 1] if i + 1 < len(argv) else ""
        if vec_env not in VEC_ENV_KINDS:
            print(f"error: --vec-env {vec_env!r} is invalid; allowed: {', '.join(VEC_ENV_KINDS)}.", file=sys.stderr)
            return 2
        del argv[i : i + 2]
    final_eval = 0
    if "--final-eval" in argv:
        i = argv.index("--final-eval")
        try:
            final_eval = int(argv[i + 1])
            assert final_eval >= 0
        except (IndexError, ValueError, AssertionError):
            print("error: --final-eval takes a number of episodes >= 0.", file=sys.stderr)
            return 2
        del argv[i : i + 2]
    if "-h" not in argv and "--help" not in argv:
        algo = _flag_value(argv, "--algo")
        if algo is None:
            argv = ["--algo", "ets_mappo", *argv]
        elif algo not in ALGOS:
            print(f"error: --algo {algo!r} is unknown; allowed: {', '.join(sorted(ALGOS))}.", file=sys.stderr)
            return 2
        env = _flag_value(argv, "--env")
        if env is None:
            argv = [*argv, "--env", "METS-v0"]
        elif env != "METS-v0":
            print(f"error: --env {env!r} is unknown; allowed: METS-v0.", file=sys.stderr)
            return 2
        trained = _flag_value(argv, "-i", "--trained-agent")
        if trained is not None and not (trained.endswith(".zip") and os.path.isfile(trained)):
            print(f"error: -i {trained!r}: no such model file (a saved .zip is expected).", file=sys.stderr)
            return 2
    # the Zoo's parser and flow, with our algorithms and experiment manager
    ZOO_ALGOS.update(ALGOS)
    zoo_train.ExperimentManager = METSExperimentManager
    METSExperimentManager.vec_env_kind = vec_env
    old_argv = sys.argv
    sys.argv = ["python -m sb3_mets.train", *argv]
    try:
        zoo_train.train()
        manager = METSExperimentManager.last
        if final_eval and manager is not None:
            _final_evaluation(manager, final_eval)
    except (CLIError, ValueError, SyntaxError, NameError, yaml.YAMLError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    finally:
        sys.argv = old_argv
    return 0


def _final_evaluation(manager, episodes: int) -> None:
    from sb3_mets.common.evaluation import summarize
    from sb3_mets.enjoy import fly, load_policy

    path = os.path.join(manager.save_path, f"{manager.env_name}.zip")
    policy, env_kwargs = load_policy(manager.algo, path, {})
    results = fly(policy, env_kwargs, episodes, seed=0)
    print(f"\nfinal evaluation of {path}: {episodes} episodes (seeds 0..{episodes - 1}), deterministic, mean ± std")
    for key, (mean, std) in summarize(results).items():
        print(f"  {key:15s} {mean:9.3f} ± {std:.3f}")


if __name__ == "__main__":
    sys.exit(main())
