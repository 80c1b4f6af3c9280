"""The runs library: what the CLIs and the experiments do with a learner, as functions.

- :mod:`~sb3_mets.runs.run_folders`: find a run's model (final, best, a checkpoint) in the Zoo's log layout;
- :mod:`~sb3_mets.runs.files`, :mod:`~sb3_mets.runs.values`: read a run's files and Zoo configs, and values
  given as text (without ``eval``);
- :mod:`~sb3_mets.runs.policies`: load a model (its provenance checked) or a planner by name;
- :mod:`~sb3_mets.runs.flights`: fly team episodes on the batched VecEnv, one PettingZoo episode, a drawn one;
- :mod:`~sb3_mets.runs.stats`: their statistics, printable lines and evaluation files;
- :mod:`~sb3_mets.runs.vec_env`: ``make_vec_env(algo=NAME)``, the VecEnv a registered algorithm learns on;
- :mod:`~sb3_mets.runs.callbacks`, :mod:`~sb3_mets.runs.progress_log`: the training's METS metrics, evaluations
  and continued logs;
- :mod:`~sb3_mets.runs.collisions`, :mod:`~sb3_mets.runs.onnx_export`, :mod:`~sb3_mets.runs.measure`: the
  collision audit, the ONNX export of an actor, measured speeds;
- :mod:`~sb3_mets.runs.training`, :mod:`~sb3_mets.runs.threads`: what a training checks and sets up around
  ``learn`` (hyperparameter keys, env values, the budget, the logger, the stop signals), torch threads;
- :mod:`~sb3_mets.runs.resume`: the command line that continues an interrupted run;
- :mod:`~sb3_mets.runs.bench_env`, :mod:`~sb3_mets.runs.bench_train`: the benchmarks' measurements.

Every expected error is a :class:`~sb3_mets.runs.errors.RunError`. Names are imported on first use, so that
``import sb3_mets.runs`` stays light.
"""

from __future__ import annotations

from sb3_mets.envs.lazy import lazy_attributes
from sb3_mets.runs.errors import RunError

_LAZY = {
    "find_model": "sb3_mets.runs.run_folders",
    "load_policy": "sb3_mets.runs.policies",
    "evaluate_team": "sb3_mets.runs.flights",
    "fly": "sb3_mets.runs.flights",
    "record_flight": "sb3_mets.runs.flights",
    "summarize": "sb3_mets.runs.stats",
    "report_lines": "sb3_mets.runs.stats",
    "write_evaluation": "sb3_mets.runs.stats",
    "make_vec_env": "sb3_mets.runs.vec_env",
}

__getattr__ = lazy_attributes(__name__, _LAZY, globals())

__all__ = ["RunError", *_LAZY]
