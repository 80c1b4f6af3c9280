"""The registry: the learners and planners the CLIs, the protocols, the search spaces and the tables know, by
name, each with what it needs (docs/architecture.md, "The registry").

A learner of ours declares its needs on its class (``algo_name``, ``env_reads``, ``label``, ``search_space``:
:class:`~sb3_mets.common.learners.mets_model.METSModelMixin`); the independent PPOs are SB3's and sb3-contrib's own
classes, whose needs :data:`sb3_mets.ippo.LEARNERS` declares. Adding a learner is its own files and its class
in one of the tuples read here (its package's variants, or :data:`BASELINES`).
"""

from __future__ import annotations

from typing import Any

from sb3_mets.common.learners.spec import LearnerSpec
from sb3_mets.heuristics import PLANNERS
from sb3_mets.ippo import LEARNERS as IPPO_LEARNERS
from sb3_mets.iql import IQL
from sb3_mets.maddpg import MADDPG, MATD3
from sb3_mets.mappo import MAPPO_VARIANTS
from sb3_mets.qmix import QMIX

#: the paper's baseline learners (Table 2; docs/environment.md, "Learners"): GCLA off
BASELINES = {cls.algo_name: cls for cls in (IQL, QMIX, MADDPG, MATD3)}

#: every learner by name, with what it needs
LEARNERS: dict[str, LearnerSpec] = {
    spec.name: spec
    for spec in (*(LearnerSpec.of(cls) for cls in (*MAPPO_VARIANTS.values(), *BASELINES.values())), *IPPO_LEARNERS)
}

#: learners: name -> SB3 algorithm class
ALGOS = {name: spec.cls for name, spec in LEARNERS.items()}

#: env values a learner reads: the learners that read the global state need the Dict observation; IQL and the
#: independent PPOs read only each UAV's own (flat) observation; the GCLA rows need ``gcla=True``
ALGO_ENV_KWARGS: dict[str, dict[str, Any]] = {name: dict(spec.env_reads) for name, spec in LEARNERS.items()}

#: the learners' and the planners' names in tables and figures
LABELS: dict[str, str] = {
    **{name: spec.label for name, spec in LEARNERS.items()},
    **{name: planner.label for name, planner in PLANNERS.items()},
}


def env_needs(algo: str) -> dict[str, Any]:
    """The env values learner ``algo`` reads (``ALGO_ENV_KWARGS[algo]``); ValueError naming the allowed names."""
    if algo not in ALGO_ENV_KWARGS:
        raise ValueError(f"algo={algo!r} is unknown; allowed: {', '.join(sorted(ALGO_ENV_KWARGS))}.")
    return dict(ALGO_ENV_KWARGS[algo])


__all__ = ["ALGOS", "ALGO_ENV_KWARGS", "BASELINES", "LABELS", "LEARNERS", "PLANNERS", "env_needs"]
