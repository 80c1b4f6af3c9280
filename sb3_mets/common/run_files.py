"""Finding and reading what a training run left in its log folder (``logs/ALGO/ENV_N/``)."""

from __future__ import annotations

import os
from typing import Any

import yaml
from rl_zoo3.utils import get_latest_run_id

from sb3_mets.common.cli import CLIError

__all__ = ["find_model", "read_run_config", "read_run_yaml"]


class _ConfigLoader(yaml.SafeLoader):
    """Safe YAML loading that also reads the OrderedDicts rl_zoo3 writes into config.yml (and nothing else)."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict:
    pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []
    return {k: v for k, v in pairs}


_ConfigLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


def find_model(algo: str, folder: str, env_id: str = "METS-v1", exp_id: int = 0, best: bool = False) -> str:
    """The model of run ``exp_id`` (0: the latest) of ``algo`` under ``folder``: final or best."""
    log_path = os.path.join(folder, algo)
    if exp_id == 0:
        exp_id = get_latest_run_id(log_path, env_id) if os.path.isdir(log_path) else 0
        if exp_id == 0:
            raise CLIError(f"No run of {algo} on {env_id} under {log_path}; train one, or give --model PATH.zip.")
    run = os.path.join(log_path, f"{env_id}_{exp_id}")
    path = os.path.join(run, "best_model.zip" if best else f"{env_id}.zip")
    if not os.path.isfile(path):
        raise CLIError(f"No model file {path}; allowed: a run folder with {env_id}.zip (or best_model.zip with --load-best).")
    return path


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
