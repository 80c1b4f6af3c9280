"""MADDPG and MATD3 on discrete moves: Gumbel-softmax actors, centralized critics (SPEC §5)."""

from sb3_mets.maddpg.maddpg import MADDPG, MATD3
from sb3_mets.maddpg.policies import CentralCritic, MADDPGPolicy, gumbel_softmax_actions

__all__ = ["MADDPG", "MATD3", "MADDPGPolicy", "CentralCritic", "gumbel_softmax_actions"]
