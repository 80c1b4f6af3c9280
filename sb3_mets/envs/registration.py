"""Env ids: ``METS-v1`` for PettingZoo-style lookup (:func:`make`) and in Gymnasium's registry.

PettingZoo has no registry of its own, so :data:`ENV_IDS` maps each id to its env module (the module has
``parallel_env``, ``raw_env`` and ``env``, as a PettingZoo env module does). In Gymnasium's registry the
same id names the joint-action single-agent view (:class:`~sb3_mets.envs.joint_env.METSJointEnv`).

A retired id (:data:`RETIRED_ENV_IDS`) raises an error that names its successor, as Gymnasium does for a
deprecated version: :func:`make` and :func:`env_module` raise :class:`EnvVersionError`, and
``gymnasium.make`` raises Gymnasium's ``DeprecatedEnv`` (the retired id is not registered, a newer version is).
"""

from __future__ import annotations

import importlib
from typing import Any

from gymnasium.error import DeprecatedEnv

__all__ = ["ENV_ID", "ENV_IDS", "RETIRED_ENV_IDS", "EnvVersionError", "env_id_problem", "make", "env_module", "register_envs"]

#: the present env id (saved models record it, :mod:`sb3_mets.common.records.provenance`)
ENV_ID = "METS-v1"
ENV_IDS = {ENV_ID: "sb3_mets.envs.mets_v1"}
#: ids whose rules no longer hold, and their successors
RETIRED_ENV_IDS = {"METS-v0": ENV_ID}


class EnvVersionError(DeprecatedEnv, ValueError):
    """A retired env version was asked for, or a model was trained on one (Gymnasium's ``DeprecatedEnv``, and a
    ``ValueError`` as the other invalid-value errors)."""


def env_id_problem(env_id: str) -> str | None:
    """None for a present id, else what is wrong with it, for an error message: ``"'METS-v0' is retired ...;
    use 'METS-v1' instead."`` or ``"'X' is unknown; allowed: ..."``."""
    if env_id in ENV_IDS:
        return None
    if env_id in RETIRED_ENV_IDS:
        return f"{env_id!r} is retired (the scenario's rules changed); use {RETIRED_ENV_IDS[env_id]!r} instead."
    return f"{env_id!r} is unknown; allowed: {', '.join(sorted(ENV_IDS))}."


def env_module(env_id: str):
    """The PettingZoo env module of an id, e.g. ``env_module("METS-v1").parallel_env(gcla=True)``."""
    problem = env_id_problem(env_id)
    if problem is not None:
        raise (EnvVersionError if env_id in RETIRED_ENV_IDS else ValueError)(f"Env id {problem}")
    return importlib.import_module(ENV_IDS[env_id])


def make(env_id: str = ENV_ID, **kwargs: Any):
    """The parallel env of an id, made from config keywords: ``make("METS-v1", n_uavs=4)``."""
    return env_module(env_id).parallel_env(**kwargs)


def register_envs() -> None:
    """Register the ids in Gymnasium's registry (done on ``import sb3_mets``; safe to call twice)."""
    import gymnasium

    for env_id in ENV_IDS:
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="sb3_mets.envs.joint_env:METSJointEnv", max_episode_steps=None)
