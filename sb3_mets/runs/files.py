"""Finding and reading what a training run left in its log folder (``logs/ALGO/ENV_N/``)."""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import yaml

from sb3_mets.runs.errors import RunError

__all__ = ["find_model", "checkpoint_steps", "default_config_path", "read_run_config", "read_run_yaml", "read_zoo_entry"]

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
    from rl_zoo3.utils import get_latest_run_id  # rl_zoo3 imports SB3 and torch: loaded when a run is looked up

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


def read_run_yaml(path: str) -> dict[str, Any]:
    """A ``config.yml`` or ``args.yml`` of a run folder, read safely (their OrderedDicts as dicts)."""
    with open(path) as f:
        try:
            return yaml.load(f, Loader=_ConfigLoader) or {}
        except yaml.YAMLError as err:
            raise RunError(f"{path} is not a readable run file: {err}") from err


def read_run_config(model_path: str, env_id: str = "METS-v1") -> dict[str, Any]:
    """The hyperparameters saved beside a model (``ENV/config.yml`` of its run folder), or {} if none."""
    path = os.path.join(os.path.dirname(os.path.abspath(model_path)), env_id, "config.yml")
    return read_run_yaml(path) if os.path.isfile(path) else {}


def default_config_path(algo: str) -> str:
    """``zoo_configs/<algo>.yml`` of this project (beside the package, as in a source checkout)."""
    return str(Path(__file__).resolve().parent.parent.parent / "zoo_configs" / f"{algo}.yml")


def read_zoo_entry(path: str, env_id: str = "METS-v1", algo: str = "the algorithm") -> dict[str, Any]:
    """The hyperparameters of ``env_id`` in a Zoo config (env-id keys, else its ``default`` entry), checked: a
    mapping with at least ``n_timesteps`` and a mapping ``env_kwargs``. A run's own ``METS-v1/config.yml`` (its
    hyperparameters as rl_zoo3 saves them, OrderedDicts included) is read as one entry, so that a run can be
    repeated from its folder. RunError names what is wrong."""
    if not os.path.isfile(path):
        raise RunError(f"No hyperparameter file {path} for --algo {algo}; give one with -conf FILE.")
    try:
        with open(path) as f:
            content = yaml.load(f, Loader=_ConfigLoader)  # safe, and reads the OrderedDicts of a run's config.yml
    except yaml.YAMLError as err:
        raise RunError(f"{path} is not valid YAML: {err}") from err
    if isinstance(content, dict) and env_id not in content and "default" not in content and "n_timesteps" in content:
        content = {env_id: content}
    if not isinstance(content, dict) or not (env_id in content or "default" in content):
        raise RunError(f"{path} has no entry for {env_id!r} nor a 'default' one (RL Zoo format: env id keys).")
    entry = content.get(env_id, content.get("default"))
    if not isinstance(entry, dict) or "n_timesteps" not in entry:
        raise RunError(f"{path}: the {env_id!r} entry must be a mapping with at least n_timesteps.")
    if not isinstance(entry.get("env_kwargs") or {}, dict):
        raise RunError(f"{path}: env_kwargs must be a mapping, got {entry['env_kwargs']!r}.")
    return dict(entry)
