"""The algorithms the CLIs know, by name, and what each needs from the env."""

from __future__ import annotations

from sb3_mets.heuristics import PLANNERS
from sb3_mets.ippo import IPPO_VARIANTS
from sb3_mets.iql import IQL
from sb3_mets.maddpg import MADDPG, MATD3
from sb3_mets.mappo import MAPPO_VARIANTS
from sb3_mets.qmix import QMIX

#: the paper's baseline learners (Table 2; docs/environment.md, "Learners"): GCLA off
BASELINES = {"iql": IQL, "qmix": QMIX, "maddpg": MADDPG, "matd3": MATD3}

#: learners: name -> SB3 algorithm class (the independent PPOs are SB3's and sb3-contrib's own classes)
ALGOS = {**MAPPO_VARIANTS, **BASELINES, **IPPO_VARIANTS}

#: env values a learner needs: the learners that read the global state need the Dict observation; IQL and the
#: independent PPOs read only each UAV's own (flat) observation
ALGO_ENV_KWARGS = {
    **{name: {"obs_type": "dict", "gcla": cls.gcla} for name, cls in MAPPO_VARIANTS.items()},
    **{name: {"obs_type": "dict" if cls.uses_state else "flat", "gcla": False} for name, cls in BASELINES.items()},
    **{name: {"obs_type": "flat", "gcla": False} for name in IPPO_VARIANTS},
}


__all__ = ["ALGOS", "ALGO_ENV_KWARGS", "BASELINES", "PLANNERS"]
