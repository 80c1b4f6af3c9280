"""Non-learning planners, run through the same evaluation path as the learners."""

from sb3_mets.heuristics.base import HeuristicPolicy
from sb3_mets.heuristics.greedy_entropy import GreedyEntropy
from sb3_mets.heuristics.lawnmower import Lawnmower
from sb3_mets.heuristics.random_policy import RandomPolicy

#: planner names as the CLIs take them (``--algo greedy_entropy``)
PLANNERS = {"random": RandomPolicy, "lawnmower": Lawnmower, "greedy_entropy": GreedyEntropy}

__all__ = ["HeuristicPolicy", "GreedyEntropy", "Lawnmower", "RandomPolicy", "PLANNERS"]
