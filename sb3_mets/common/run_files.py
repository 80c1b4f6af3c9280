"""Finding and reading what a training run left in its log folder (``logs/ALGO/ENV_N/``)."""

from __future__ import annotations

import os
import re
from typing import Any

import yaml
from rl_zoo3.utils import get_latest_run_id

from sb3_mets.common.cli import CLIError

__all__ = ["find_model", "checkpoint_steps", "read_run_config", "read_run_yaml"]

#: the checkpoints of ``--save-freq`` (SB3's CheckpointCallback with the Zoo's prefix); N counts agent-steps
_CHECKPOINT = re.compile(r"rl_model_(\d+)_steps\.zip")


class _ConfigLoader(yaml.SafeLoader):
    """Safe YAML loading that also reads the OrderedDicts rl_zoo3 writes into config.yml (and nothing else)."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict:
    pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []
    return {k: v for k, v in pairs}


_ConfigLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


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
    log_path = os.path.join(folder, algo)
    if exp_id == 0:
        exp_id = get_latest_run_id(log_path, env_id) if os.path.isdir(log_path) else 0
        if exp_id == 0:
            raise CLIError(f"No run of {algo} on {env_id} under {log_path}; train one, or give --model PATH.zip.")
    run = os.path.join(log_path, f"{env_id}_{exp_id}")
    if checkpoint is not None or last_checkpoint:
        steps = checkpoint_steps(run)
        listed = ", ".join(map(str, steps)) or "none (train with --save-freq N to write them)"
        if last_checkpoint:
            if not steps:
                raise CLIError(f"--load-last-checkpoint: {run} has no checkpoint rl_model_<N>_steps.zip; available: {listed}.")
            checkpoint = steps[-1]
        elif checkpoint not in steps:
            raise CLIError(
                f"--load-checkpoint {checkpoint}: {run} has no rl_model_{checkpoint}_steps.zip; available: {listed}."
            )
        return os.path.join(run, f"rl_model_{checkpoint}_steps.zip")
    path = os.path.join(run, "best_model.zip" if best else f"{env_id}.zip")
    if not os.path.isfile(path):
        raise CLIError(f"No model file {path}; allowed: a run folder with {env_id}.zip (or best_model.zip with --load-best).")
    return path


def checkpoint_steps(run: str) -> list[int]:
    """The agent-step counts of the checkpoints in a run folder (SB3's ``rl_model_<N>_steps.zip``), ascending."""
    found = []
    for name in os.listdir(run) if os.path.isdir(run) else ():
        match = _CHECKPOINT.fullmatch(name)
        if match:
            found.append(int(match.group(1)))
    return sorted(found)


def read_run_yaml(path: str) -> dict[str, Any]:
    """A ``config.yml`` or ``args.yml`` of a run folder, read safely (their OrderedDicts as dicts)."""
    with open(path) as f:
        try:
            return yaml.load(f, Loader=_ConfigLoader) or {}
        except yaml.YAMLError as err:
            raise CLIError(f"{path} is not a readable run file: {err}") from err


def read_run_config(model_path: str, env_id: str = "METS-v1") -> dict[str, Any]:
    """The hyperparameters saved beside a model (``ENV/config.yml`` of its run folder), or {} if none."""
    path = os.path.join(os.path.dirname(os.path.abspath(model_path)), env_id, "config.yml")
    return read_run_yaml(path) if os.path.isfile(path) else {}
