"""The name under which the saved MAPPO-family models' ``policy_kwargs`` find the critics' extractors: SB3 pickles
those classes by module, and every such ``.zip`` in trained_agents/ names ``sb3_mets.common.extractors``. The
classes are defined in :mod:`sb3_mets.common.nets.extractors`."""

from sb3_mets.common.nets.extractors import StateMLPExtractor, STEEExtractor

__all__ = ["STEEExtractor", "StateMLPExtractor"]
