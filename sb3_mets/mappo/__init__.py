"""MAPPO and the paper's variants: ``mappo``, ``stee_mappo``, ``gcla_mappo``, ``ets_mappo`` (SPEC §5)."""

from sb3_mets.mappo.mappo import ETSMAPPO, GCLAMAPPO, MAPPO, STEEMAPPO
from sb3_mets.mappo.policies import MAPPOPolicy, MultiInputPolicy

#: the four rows of SPEC §5 by name
MAPPO_VARIANTS = {"mappo": MAPPO, "stee_mappo": STEEMAPPO, "gcla_mappo": GCLAMAPPO, "ets_mappo": ETSMAPPO}

__all__ = ["MAPPO", "STEEMAPPO", "GCLAMAPPO", "ETSMAPPO", "MAPPOPolicy", "MultiInputPolicy", "MAPPO_VARIANTS"]
