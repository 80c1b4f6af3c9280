"""The METS-v1 environment: config, batched core, PettingZoo env, rendering and SB3 vector envs.

The SB3 vector envs (``METSVecEnv``, ``build_vec_env``, ...) are imported on first use: SB3 imports torch,
which the simulation itself (and a deployed actor, :mod:`sb3_mets.deploy`) does not need;
``METSBatchEnv`` is the native vector env without SB3's base class, for processes that only simulate.
"""

from __future__ import annotations

from sb3_mets.envs.config import METSConfig
from sb3_mets.envs.core import ACTION_NAMES, METRIC_KEYS, METSCore
from sb3_mets.envs.lazy import lazy_attributes
from sb3_mets.envs.mets_v1 import METSParallelEnv, parallel_env, raw_env
from sb3_mets.envs.registration import ENV_ID, ENV_IDS, EnvVersionError, make, register_envs

_LAZY = {
    "METSBatchEnv": "sb3_mets.envs.batch_env",
    "METSVecEnv": "sb3_mets.envs.native_vec_env",
    "VEC_ENV_KINDS": "sb3_mets.envs.vec_env",
    "METSVecMonitor": "sb3_mets.envs.vec_env",
    "SuperSuitVecEnv": "sb3_mets.envs.vec_env",
    "build_vec_env": "sb3_mets.envs.vec_env",
}


__getattr__ = lazy_attributes(__name__, _LAZY, globals())


__all__ = [
    "METSConfig",
    "METSCore",
    "METSParallelEnv",
    "METSBatchEnv",
    "METSVecEnv",
    "METSVecMonitor",
    "VEC_ENV_KINDS",
    "SuperSuitVecEnv",
    "ACTION_NAMES",
    "METRIC_KEYS",
    "ENV_ID",
    "ENV_IDS",
    "EnvVersionError",
    "make",
    "build_vec_env",
    "parallel_env",
    "raw_env",
    "register_envs",
]
