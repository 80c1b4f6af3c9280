"""MADDPG and MATD3 on discrete moves: Gumbel-softmax actors, centralized critics (docs/environment.md, "Learners")."""

from sb3_mets.maddpg.maddpg import MADDPG, MATD3
from sb3_mets.maddpg.policies import CentralCritic, MADDPGPolicy, gumbel_softmax_actions

__all__ = ["MADDPG", "MATD3", "MADDPGPolicy", "CentralCritic", "gumbel_softmax_actions"]
