"""IQL: independent Q-learning with a shared Q-network (docs/environment.md, "Learners")."""

from sb3_mets.iql.iql import IQL
from sb3_mets.iql.policies import AgentQPolicy

__all__ = ["IQL", "AgentQPolicy"]
