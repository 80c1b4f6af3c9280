"""What the project needs of a learner, declared once (docs/architecture.md, "The registry"): the registry
(``sb3_mets.algos.LEARNERS``) holds one :class:`LearnerSpec` per name, and the CLIs, the protocols, the search
spaces and the tables read it."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["LearnerSpec"]


@dataclass(frozen=True)
class LearnerSpec:
    """A learner by name: its SB3 algorithm class, the env values it reads (its VecEnv is built with them, a
    contradicting value refused), its name in tables and figures, and its Optuna search space (a key of
    ``sb3_mets.hpo.SPACES``)."""

    name: str
    cls: type
    env_reads: Mapping[str, Any]
    label: str
    search_space: str

    @classmethod
    def of(cls, algo: type) -> LearnerSpec:
        """A learner of ours, from the class attributes it declares
        (:class:`~sb3_mets.common.learners.mets_model.METSModelMixin`)."""
        return cls(algo.algo_name, algo, dict(algo.env_reads), algo.label, algo.search_space)
