"""Env ids: ``METS-v0`` for PettingZoo-style lookup (:func:`make`) and in Gymnasium's registry.

PettingZoo has no registry of its own, so :data:`ENV_IDS` maps each id to its env module (the module has
``parallel_env``, ``raw_env`` and ``env``, as a PettingZoo env module does). In Gymnasium's registry the
same id names the joint-action single-agent view (:class:`~sb3_mets.envs.joint_env.METSJointEnv`).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["ENV_IDS", "make", "env_module", "register_envs"]

ENV_IDS = {"METS-v0": "sb3_mets.envs.mets_v0"}


def env_module(env_id: str):
    """The PettingZoo env module of an id, e.g. ``env_module("METS-v0").parallel_env(gcla=True)``."""
    if env_id not in ENV_IDS:
        raise ValueError(f"Unknown env id {env_id!r}; allowed: {', '.join(sorted(ENV_IDS))}.")
    return importlib.import_module(ENV_IDS[env_id])


def make(env_id: str = "METS-v0", **kwargs: Any):
    """The parallel env of an id, made from config keywords: ``make("METS-v0", n_uavs=4)``."""
    return env_module(env_id).parallel_env(**kwargs)


def register_envs() -> None:
    """Register the ids in Gymnasium's registry (done on ``import sb3_mets``; safe to call twice)."""
    import gymnasium

    for env_id in ENV_IDS:
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="sb3_mets.envs.joint_env:METSJointEnv", max_episode_steps=None)
