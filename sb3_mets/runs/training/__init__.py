"""Training: what it checks before it starts (:mod:`~sb3_mets.runs.training.checks`: hyperparameter keys, env
values, the budget), what runs around ``learn`` (:mod:`~sb3_mets.runs.training.session`: the logger and its
continued ``progress.csv``, the continued count, the stop signals), and its callbacks
(:mod:`~sb3_mets.runs.training.callbacks`: the METS metrics and team-episode evaluations)."""
