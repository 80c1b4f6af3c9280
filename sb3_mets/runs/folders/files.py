"""Finding and reading what a training run left in its log folder (``logs/ALGO/ENV_N/``)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from sb3_mets.runs.errors import RunError

__all__ = ["default_config_path", "read_run_config", "read_run_yaml", "read_zoo_entry", "zoo_config_folder"]


class _ConfigLoader(yaml.SafeLoader):
    """Safe YAML loading that also reads the OrderedDicts rl_zoo3 writes into config.yml (and nothing else)."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict:
    pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []
    return {k: v for k, v in pairs}


_ConfigLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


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


def zoo_config_folder() -> Path:
    """The folder of the Zoo configs: ``sb3_mets/zoo_configs/`` in an installed package (the build copies them
    there, setup.py), else ``zoo_configs/`` beside the package (a source checkout, an editable install)."""
    package = Path(__file__).resolve().parents[2]  # sb3_mets/, from sb3_mets/runs/folders/
    inside = package / "zoo_configs"
    return inside if inside.is_dir() else package.parent / "zoo_configs"


def default_config_path(algo: str) -> str:
    """``<algo>.yml`` in :func:`zoo_config_folder`."""
    return str(zoo_config_folder() / f"{algo}.yml")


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
