"""The METS-v0 environment: config, batched core, PettingZoo env, rendering and SB3 vector envs."""

from sb3_mets.envs.config import METSConfig
from sb3_mets.envs.core import ACTION_NAMES, METRIC_KEYS, METSCore
from sb3_mets.envs.mets_v0 import METSParallelEnv, parallel_env, raw_env
from sb3_mets.envs.native_vec_env import METSVecEnv
from sb3_mets.envs.registration import ENV_IDS, make, register_envs
from sb3_mets.envs.vec_env import VEC_ENV_KINDS, METSVecMonitor, SuperSuitVecEnv, make_vec_env

__all__ = [
    "METSConfig",
    "METSCore",
    "METSParallelEnv",
    "METSVecEnv",
    "METSVecMonitor",
    "VEC_ENV_KINDS",
    "SuperSuitVecEnv",
    "ACTION_NAMES",
    "METRIC_KEYS",
    "ENV_IDS",
    "make",
    "make_vec_env",
    "parallel_env",
    "raw_env",
    "register_envs",
]
