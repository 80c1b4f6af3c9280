"""Evaluation: a model (its provenance checked) or a planner loaded by name (:mod:`~sb3_mets.runs.evaluation.policies`),
flown in team episodes (:mod:`~sb3_mets.runs.evaluation.flights`), their statistics and files
(:mod:`~sb3_mets.runs.evaluation.stats`), and the collision audit (:mod:`~sb3_mets.runs.evaluation.collisions`)."""
