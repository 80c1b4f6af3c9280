"""The VecEnv a registered algorithm learns on, by its name: ``make_vec_env(8, algo="ets_mappo")``."""

from __future__ import annotations

from typing import Any

from sb3_mets.algos import env_needs
from sb3_mets.envs import vec_env

__all__ = ["make_vec_env"]


def make_vec_env(n_copies: int = 1, *args: Any, algo: str | None = None, **kwargs: Any):
    """:func:`sb3_mets.envs.build_vec_env` (the METS VecEnv of a scenario), and with ``algo`` (a name of
    ``sb3_mets.algos.ALGOS``) the env values that algorithm reads are set (the Dict observation for the learners
    that read the global state, GCLA for the GCLA rows); a value given that contradicts them raises ValueError,
    so does an unknown name."""
    if algo is None:
        return vec_env.build_vec_env(n_copies, *args, **kwargs)
    return vec_env.build_vec_env(n_copies, *args, required=env_needs(algo), required_by=f"algo={algo!r}", **kwargs)
