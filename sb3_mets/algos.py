"""The registry: the algorithms the CLIs and the runs library know, by name, and the env values each reads.

A learner of ours declares its name (``algo_name``) and the env values it reads (``env_reads``) itself; the
independent PPOs are SB3's and sb3-contrib's own classes, whose env values :data:`sb3_mets.ippo.ENV_READS` gives.
"""

from __future__ import annotations

from typing import Any

from sb3_mets.heuristics import PLANNERS
from sb3_mets.ippo import ENV_READS as IPPO_ENV_READS
from sb3_mets.ippo import IPPO_VARIANTS
from sb3_mets.iql import IQL
from sb3_mets.maddpg import MADDPG, MATD3
from sb3_mets.mappo import MAPPO_VARIANTS
from sb3_mets.qmix import QMIX

#: the paper's baseline learners (Table 2; docs/environment.md, "Learners"): GCLA off
BASELINES = {"iql": IQL, "qmix": QMIX, "maddpg": MADDPG, "matd3": MATD3}

#: learners: name -> SB3 algorithm class (the independent PPOs are SB3's and sb3-contrib's own classes)
ALGOS = {**MAPPO_VARIANTS, **BASELINES, **IPPO_VARIANTS}

#: env values a learner reads: the learners that read the global state need the Dict observation; IQL and the
#: independent PPOs read only each UAV's own (flat) observation; the GCLA rows need ``gcla=True``
ALGO_ENV_KWARGS: dict[str, dict[str, Any]] = {
    **{name: dict(cls.env_reads) for name, cls in {**MAPPO_VARIANTS, **BASELINES}.items()},
    **{name: dict(IPPO_ENV_READS) for name in IPPO_VARIANTS},
}


def env_needs(algo: str) -> dict[str, Any]:
    """The env values learner ``algo`` reads (``ALGO_ENV_KWARGS[algo]``); ValueError naming the allowed names."""
    if algo not in ALGO_ENV_KWARGS:
        raise ValueError(f"algo={algo!r} is unknown; allowed: {', '.join(sorted(ALGO_ENV_KWARGS))}.")
    return dict(ALGO_ENV_KWARGS[algo])


__all__ = ["ALGOS", "ALGO_ENV_KWARGS", "BASELINES", "PLANNERS", "env_needs"]
