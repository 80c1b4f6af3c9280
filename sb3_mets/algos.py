"""The algorithms the CLIs know, by name, and what each needs from the env."""

from __future__ import annotations

from sb3_mets.heuristics import PLANNERS
from sb3_mets.mappo import MAPPO_VARIANTS

#: learners: name -> SB3 algorithm class
ALGOS = dict(MAPPO_VARIANTS)

#: env values a learner needs (the MAPPO family's centralized critic reads the Dict "state")
ALGO_ENV_KWARGS = {name: {"obs_type": "dict", "gcla": cls.gcla} for name, cls in MAPPO_VARIANTS.items()}

__all__ = ["ALGOS", "ALGO_ENV_KWARGS", "PLANNERS"]
