"""A run folder in the RL Zoo's log layout (``logs/ALGO/ENV_N/``): its model (final, best, or a checkpoint), a
log folder checked writable before a training, and a run folder left empty by a failed one removed."""

from __future__ import annotations

import os
import re
import shutil
import tempfile

from sb3_mets.runs.errors import RunError

__all__ = ["find_model", "checkpoint_steps", "check_writable", "discard_empty_run"]

#: the checkpoints of ``--save-freq`` (SB3's CheckpointCallback with the Zoo's prefix); N counts agent-steps
_CHECKPOINT = re.compile(r"rl_model_(\d+)_steps\.zip")


def find_model(
    algo: str,
    folder: str,
    env_id: str = "METS-v1",
    exp_id: int = 0,
    best: bool = False,
    checkpoint: int | None = None,
    last_checkpoint: bool = False,
) -> str:
    """The model of run ``exp_id`` (0: the latest) of ``algo`` under ``folder``: final, best, or a checkpoint.

    :param checkpoint: the checkpoint ``--save-freq`` wrote after this many agent-steps (``rl_model_<N>_steps.zip``)
    :param last_checkpoint: the checkpoint with the most agent-steps
    """
    from stable_baselines3.common.utils import get_latest_run_id  # SB3 imports torch: loaded when a run is looked up

    log_path = os.path.join(folder, algo)
    if exp_id == 0:
        exp_id = get_latest_run_id(log_path, env_id) if os.path.isdir(log_path) else 0
        if exp_id == 0:
            raise RunError(f"No run of {algo} on {env_id} under {log_path}; train one, or give --model PATH.zip.")
    run = os.path.join(log_path, f"{env_id}_{exp_id}")
    if checkpoint is not None or last_checkpoint:
        steps = checkpoint_steps(run)
        listed = ", ".join(map(str, steps)) or "none (train with --save-freq N to write them)"
        if last_checkpoint:
            if not steps:
                raise RunError(f"--load-last-checkpoint: {run} has no checkpoint rl_model_<N>_steps.zip; available: {listed}.")
            checkpoint = steps[-1]
        elif checkpoint not in steps:
            raise RunError(
                f"--load-checkpoint {checkpoint}: {run} has no rl_model_{checkpoint}_steps.zip; available: {listed}."
            )
        return os.path.join(run, f"rl_model_{checkpoint}_steps.zip")
    path = os.path.join(run, "best_model.zip" if best else f"{env_id}.zip")
    if not os.path.isfile(path):
        raise RunError(f"No model file {path}; allowed: a run folder with {env_id}.zip (or best_model.zip with --load-best).")
    return path


def checkpoint_steps(run: str) -> list[int]:
    """The agent-step counts of the checkpoints in a run folder (SB3's ``rl_model_<N>_steps.zip``), ascending."""
    found = []
    for name in os.listdir(run) if os.path.isdir(run) else ():
        match = _CHECKPOINT.fullmatch(name)
        if match:
            found.append(int(match.group(1)))
    return sorted(found)


def check_writable(folder: str) -> None:
    """A RunError before training, not after it, when the log folder cannot be written."""
    try:
        os.makedirs(folder, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write_test_"):
            pass
    except OSError as err:
        raise RunError(f"cannot write to the log folder {folder!r} ({err.strerror}); give a writable one with -f.") from err


def discard_empty_run(run_folder: str) -> None:
    """Remove a run folder that holds no model (a training that failed before saving any), and its algorithm's
    folder if that run was all it held: no empty runs are left to be found as the latest."""
    if not os.path.isdir(run_folder) or any(name.endswith(".zip") for name in os.listdir(run_folder)):
        return
    shutil.rmtree(run_folder, ignore_errors=True)
    algo_folder = os.path.dirname(run_folder)
    if os.path.isdir(algo_folder) and not os.listdir(algo_folder):
        os.rmdir(algo_folder)
