"""The record a saved model carries and the one check that refuses a wrong model.

SB3's ``save`` writes a model's attributes into the ``data`` of its ``.zip``; an sb3_mets model carries three:
``sb3_mets_algo`` (the registered name of the algorithm that made it), ``env_id`` (the METS version it learned
on) and ``env_config`` (its scenario). :func:`check_model` reads them, without unpickling anything, and every
loader calls it: a learner's ``load``, the runs library's :func:`~sb3_mets.runs.evaluation.policies.load_policy` and the
training's ``-i`` / ``--resume``.
"""

from __future__ import annotations

import json
import os
import pathlib
import zipfile
from typing import Any

from sb3_mets.envs import METSConfig
from sb3_mets.envs.registration import ENV_ID, ENV_IDS, RETIRED_ENV_IDS, EnvVersionError

__all__ = [
    "ALGO_RECORD",
    "SHAPE_KEYS",
    "WrongModelError",
    "check_model",
    "env_version_problem",
    "mets_config_of",
    "record_origin",
    "saved_data",
    "scenario_mismatch",
    "wrong_model_problem",
]

#: the model attribute (so the key of its saved ``data``) naming the sb3_mets algorithm that made it
ALGO_RECORD = "sb3_mets_algo"

#: scenario keys that set the size or meaning of the observation: a model acts only where they are its own
SHAPE_KEYS = ("grid_size", "n_uavs", "obstacle_radius", "gcla", "agent_id", "obs_type", "privileged_state")
#: those of the ego observation (docs/environment.md, "The ego observation"), whose shape no team or map changes
EGO_SHAPE_KEYS = ("obs_type", "ego_canvas", "ego_scales", "ego_plan", "ego_agent_state", "ego_escape_cue", "gcla")


class WrongModelError(ValueError):
    """A model loaded or flown as another sb3_mets algorithm than the one that made it, or one without records."""


def saved_data(path) -> dict[str, Any]:
    """The JSON ``data`` of an SB3 .zip (a path, as SB3's ``load`` finds it, or a file object), read without
    unpickling anything; {} where it cannot be read (SB3's ``load`` then says why)."""
    try:
        if isinstance(path, (str, os.PathLike)):
            file = pathlib.Path(path)
            if not file.exists() and pathlib.Path(f"{file}.zip").exists():
                file = pathlib.Path(f"{file}.zip")
            with zipfile.ZipFile(file) as archive:
                text = archive.read("data")
        else:
            position = path.tell()
            try:
                with zipfile.ZipFile(path) as archive:
                    text = archive.read("data")
            finally:
                path.seek(position)
        data = json.loads(text)
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return {}
    return data if isinstance(data, dict) else {}


def check_model(path, algo: str | None, fix: str, require_record: bool = False) -> dict[str, Any]:
    """The saved data of the model at ``path``, once it may be loaded as the sb3_mets algorithm ``algo``.

    :param fix: what the caller's user does instead, ending the message of a wrong model (``{made}`` is replaced
        by the algorithm that made it), e.g. ``"--algo {made}"``
    :param require_record: also refuse a model without METS records (saved by another program: its env version
        and scenario are unknown)
    :raises EnvVersionError: the model learned on a retired env version
    :raises WrongModelError: another sb3_mets algorithm made it, or (``require_record``) it records nothing
    """
    data = saved_data(path)
    where = f"{path}: " if isinstance(path, (str, os.PathLike)) else ""
    problem = env_version_problem(data)
    if problem is not None:
        raise EnvVersionError(where + problem)
    problem = wrong_model_problem(data, algo)
    if problem is not None:
        raise WrongModelError(f"{where}{problem[:-1]} ({fix.format(made=data[ALGO_RECORD])}).")
    if require_record and data and not data.get("env_config"):
        raise WrongModelError(
            f"{path} records no METS env id or scenario, so its env version is unknown; allowed: a model saved by "
            "sb3_mets.train, or one given its records by sb3_mets.common.records.provenance.record_origin(model, algo) "
            "before saving."
        )
    return data


def wrong_model_problem(data: dict[str, Any], asked: str | None) -> str | None:
    """None if a model's saved data may be loaded as the sb3_mets algorithm ``asked``, else a message naming the
    algorithm (and scenario) that made it and the one asked for. A model that records no algorithm (saved by
    another program) is not judged here."""
    made = data.get(ALGO_RECORD)
    if not made or asked is None or made == asked:
        return None
    where = f"{data.get('env_id', 'an unrecorded env')}{_scenario_words(data.get('env_config'))}"
    return f"this model was made by {made} on {where}, not by {asked}; {asked} cannot load it: load it as {made}."


def env_version_problem(data: dict[str, Any]) -> str | None:
    """None if a model's saved data is of the present env version, else why not.

    A METS model (one with ``env_config``) records the env id it was trained on in ``env_id``; a METS model
    without that record was trained on METS-v0, which had none."""
    if not data.get("env_config"):
        return None  # not a METS model: no rules of ours to check
    env_id = data.get("env_id", "METS-v0")
    if env_id in ENV_IDS:
        return None
    if env_id in RETIRED_ENV_IDS:
        new = RETIRED_ENV_IDS[env_id]
        return (
            f"this model was trained on {env_id}, whose rules were retired; {new} has other rules, which its policy "
            f"did not learn: retrain it on {new}."
        )
    return f"this model was trained on {env_id!r}, which this sb3_mets does not know; allowed: {', '.join(sorted(ENV_IDS))}."


def scenario_mismatch(model_config: dict[str, Any] | None, asked: dict[str, Any]) -> str | None:
    """None if a model made for ``model_config`` can act in the scenario ``asked`` (config values), else a
    message naming each differing key, e.g. "grid_size (20, 20) in the model vs (30, 30) asked"."""
    if not model_config:
        return None
    mine = METSConfig.from_kwargs(**model_config).to_dict()
    theirs = METSConfig.from_kwargs(**asked).to_dict()
    keys = EGO_SHAPE_KEYS if mine["obs_type"] in ("ego", "ego_dict") else SHAPE_KEYS
    diffs = [f"{k} {_show(mine[k])} in the model vs {_show(theirs[k])} asked" for k in keys if mine[k] != theirs[k]]
    if not diffs:
        return None
    return (
        "the model was made for another scenario: " + "; ".join(diffs) + ". These keys set the observation, so the "
        "model cannot act there; allowed: the model's values for them (others, such as max_steps or n_targets, may change)."
    )


def record_origin(model: Any, algo: str) -> Any:
    """Set on ``model`` what its ``.zip`` must say: the sb3_mets algorithm ``algo`` that made it, and the env id and
    scenario of its METS env (``env_id``, ``env_config``). For any SB3 model (e.g. ``PPO`` of ``ippo``, which has
    no such attributes of its own); returns the model."""
    setattr(model, ALGO_RECORD, algo)
    config = mets_config_of(getattr(model, "env", None))
    if config is not None:
        model.env_id = ENV_ID
        model.env_config = config.fixed().to_dict()  # the scenario it flies unless told otherwise
        model.scenario_ranges = config.to_dict()["scenario_ranges"]  # what it trained over, or None
    return model


def mets_config_of(env: Any) -> METSConfig | None:
    """The :class:`~sb3_mets.envs.METSConfig` behind a VecEnv (None when there is none, or it is not METS)."""
    if env is None:
        return None
    try:
        config = env.get_attr("config")[0]
    except (AttributeError, IndexError):
        return None
    return config if isinstance(config, METSConfig) else None


def _scenario_words(env_config: dict[str, Any] | None) -> str:
    """The values of a saved scenario that are not the defaults, as " (scenario: gcla=True, obs_type='dict')"."""
    if not env_config:
        return ""
    try:
        mine, default = METSConfig.from_kwargs(**env_config).to_dict(), METSConfig().to_dict()
    except (TypeError, ValueError):
        return ""
    changed = [f"{k}={_show(v)}" for k, v in mine.items() if v != default.get(k)]
    return f" (scenario: {', '.join(changed) or 'the defaults'})"


def _show(v: Any) -> str:
    return f"{tuple(v)[0]}×{tuple(v)[1]}" if isinstance(v, (list, tuple)) and len(v) == 2 else repr(v)
