"""QMIX: monotonic value decomposition with hypernetworks on the global state (docs/environment.md, "Learners")."""

from sb3_mets.qmix.policies import QMixer, QMIXPolicy
from sb3_mets.qmix.qmix import QMIX

__all__ = ["QMIX", "QMIXPolicy", "QMixer"]
