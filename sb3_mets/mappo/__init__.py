"""MAPPO and the paper's variants: ``mappo``, ``stee_mappo``, ``gcla_mappo``, ``ets_mappo`` (Table 5), and ours
beside them: ``ets_mappo_conv`` (a convolutional LSFV branch in the actor), ``stee_mappo_masked`` and
``ets_mappo_masked`` (the known-obstacle action masks), ``ego_mappo`` (the ego observation, any team and map):
docs/environment.md, "Learners"."""

from sb3_mets.mappo.mappo import (
    ETSMAPPO,
    GCLAMAPPO,
    MAPPO,
    STEEMAPPO,
    EgoMAPPO,
    ETSMAPPOConv,
    ETSMAPPOMasked,
    STEEMAPPOMasked,
)
from sb3_mets.mappo.policies import MAPPOPolicy, MultiInputPolicy

#: the four rows of Table 5 by name, and ours (docs/environment.md, "Learners"), each under its ``algo_name``
MAPPO_VARIANTS = {
    cls.algo_name: cls
    for cls in (MAPPO, STEEMAPPO, GCLAMAPPO, ETSMAPPO, ETSMAPPOConv, STEEMAPPOMasked, ETSMAPPOMasked, EgoMAPPO)
}

__all__ = [
    "MAPPO",
    "STEEMAPPO",
    "GCLAMAPPO",
    "ETSMAPPO",
    "ETSMAPPOConv",
    "STEEMAPPOMasked",
    "ETSMAPPOMasked",
    "EgoMAPPO",
    "MAPPOPolicy",
    "MultiInputPolicy",
    "MAPPO_VARIANTS",
]
