"""MAPPO and the paper's variants: ``mappo``, ``stee_mappo``, ``gcla_mappo``, ``ets_mappo`` (SPEC §5), and ours
beside them: ``ets_mappo_conv`` (a convolutional LSFV branch in the actor)."""

from sb3_mets.mappo.mappo import ETSMAPPO, GCLAMAPPO, MAPPO, STEEMAPPO, ETSMAPPOConv
from sb3_mets.mappo.policies import MAPPOPolicy, MultiInputPolicy

#: the four rows of SPEC §5 by name, and ours
MAPPO_VARIANTS = {
    "mappo": MAPPO,
    "stee_mappo": STEEMAPPO,
    "gcla_mappo": GCLAMAPPO,
    "ets_mappo": ETSMAPPO,
    "ets_mappo_conv": ETSMAPPOConv,
}

__all__ = ["MAPPO", "STEEMAPPO", "GCLAMAPPO", "ETSMAPPO", "ETSMAPPOConv", "MAPPOPolicy", "MultiInputPolicy", "MAPPO_VARIANTS"]
