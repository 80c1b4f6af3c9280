"""sb3_mets: multi-UAV escape target search (ETS-MAPPO) for the Stable-Baselines3 ecosystem.

The env is imported here (``import sb3_mets`` registers METS-v1 and needs no torch); the algorithms, the planners
and ``make_vec_env`` are public names resolved on first use, as sb3-contrib gives them::

    from sb3_mets import ETSMAPPO, QMIX, GreedyEntropy, make_vec_env

and the helpers the examples use: ``METSMetricsCallback`` (the METS metrics in SB3's logs), ``evaluate_team``
(team episodes of a model or planner on a METS VecEnv) and ``summarize`` (their mean and std per metric).
"""

from __future__ import annotations

from sb3_mets.envs import METSConfig, make, parallel_env, register_envs
from sb3_mets.envs.lazy import lazy_attributes
from sb3_mets.version import __version__

register_envs()

#: public name -> the module that defines it (imported on first use: SB3, and so torch, only when asked for)
_LAZY = {
    "MAPPO": "sb3_mets.mappo",
    "STEEMAPPO": "sb3_mets.mappo",
    "GCLAMAPPO": "sb3_mets.mappo",
    "ETSMAPPO": "sb3_mets.mappo",
    "EgoMAPPO": "sb3_mets.mappo",
    "QMIX": "sb3_mets.qmix",
    "IQL": "sb3_mets.iql",
    "MADDPG": "sb3_mets.maddpg",
    "MATD3": "sb3_mets.maddpg",
    "RandomPolicy": "sb3_mets.heuristics",
    "Lawnmower": "sb3_mets.heuristics",
    "GreedyEntropy": "sb3_mets.heuristics",
    "make_vec_env": "sb3_mets.runs.vec_env",
    "METSMetricsCallback": "sb3_mets.runs.training.callbacks",
    "evaluate_team": "sb3_mets.runs.evaluation.flights",
    "summarize": "sb3_mets.runs.evaluation.stats",
}


__getattr__ = lazy_attributes(__name__, _LAZY, globals())


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = ["METSConfig", "make", "parallel_env", "__version__", *_LAZY]
