"""sb3_mets: multi-UAV escape target search (ETS-MAPPO) for the Stable-Baselines3 ecosystem."""

from sb3_mets.envs import METSConfig, make, make_vec_env, parallel_env, register_envs
from sb3_mets.version import __version__

register_envs()

__all__ = ["METSConfig", "make", "make_vec_env", "parallel_env", "__version__"]
