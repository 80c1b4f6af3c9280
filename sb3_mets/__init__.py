"""sb3_mets: multi-UAV escape target search (ETS-MAPPO) for the Stable-Baselines3 ecosystem."""

from __future__ import annotations

from typing import Any

from sb3_mets.envs import METSConfig, make, parallel_env, register_envs
from sb3_mets.version import __version__

register_envs()


def __getattr__(name: str) -> Any:
    if name == "make_vec_env":  # imported on first use: SB3 (and so torch) is not needed by the env alone
        from sb3_mets.envs import make_vec_env

        return make_vec_env
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["METSConfig", "make", "make_vec_env", "parallel_env", "__version__"]
