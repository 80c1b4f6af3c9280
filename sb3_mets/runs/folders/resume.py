"""Continue an interrupted training: the command line that resumes a run folder from its own files."""

from __future__ import annotations

import os
import sys
import zipfile

from sb3_mets.envs.registration import RETIRED_ENV_IDS
from sb3_mets.runs.errors import RunError
from sb3_mets.runs.folders.files import read_run_yaml

__all__ = ["resume_arguments", "resume_command", "shorter_path"]


def resume_arguments(run: str) -> list[str]:
    """The command line that continues run folder ``run``: its args.yml, with its config.yml as -conf."""
    for old, new in RETIRED_ENV_IDS.items():
        if os.path.isdir(os.path.join(run, old)):
            raise RunError(
                f"--resume {run!r}: this run was trained on {old}, whose rules were retired; train a new run on {new}."
            )
    params = os.path.join(run, "METS-v1")
    for name in ("args.yml", "config.yml"):
        if not os.path.isfile(os.path.join(params, name)):
            raise RunError(f"--resume {run!r}: no {name} in {params}; allowed: a run folder made by sb3_mets.train.")
    model = os.path.join(run, "METS-v1.zip")
    if not os.path.isfile(model):
        raise RunError(f"--resume {run!r}: no saved model METS-v1.zip in it to continue from.")
    if not zipfile.is_zipfile(model):
        raise RunError(f"--resume {run}: {model} is not a saved model (no zip file): the run cannot go on from it.")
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
    if isinstance(args.get("n_timesteps"), int) and args["n_timesteps"] <= 0:
        del args["n_timesteps"]  # started without -n (recorded as rl_zoo3's -1): the config's budget
    for key, flag in flags.items():
        if args.get(key) is not None:
            out += [flag, str(args[key])]
    if args.get("eval_env_kwargs"):
        out += ["--eval-env-kwargs", *(f"{k}:{v!r}" for k, v in args["eval_env_kwargs"].items())]
    if args.get("tensorboard_log"):
        out += ["-tb", str(args["tensorboard_log"])]
    if args.get("save_replay_buffer"):
        out.append("--save-replay-buffer")
    if args.get("vec_env"):
        out += ["--vec-env", str(args["vec_env"])]
    return out


def resume_command(run: str) -> str:
    """The command that continues run folder ``run``, with the interpreter that runs this one."""
    return f"{shorter_path(sys.executable)} -m sb3_mets.train --resume {run}"


def shorter_path(path: str) -> str:
    """``path`` relative to the current folder where that is shorter (``.venv/bin/python``), else as given."""
    try:
        relative = os.path.relpath(path)
    except ValueError:  # another drive (Windows)
        return path
    return relative if len(relative) < len(path) else path
