"""The paper's experiment protocol: ``python -m sb3_mets.experiments paper`` (docs/environment.md, "Protocol")."""

from sb3_mets.experiments.paper import ABLATION_ALGOS, DEFAULT_ALGOS, PAPER_ALGOS, run_paper

__all__ = ["run_paper", "PAPER_ALGOS", "ABLATION_ALGOS", "DEFAULT_ALGOS"]
