"""The runs library: what the CLIs and the experiments do with a learner, as functions, by idea:

- :mod:`~sb3_mets.runs.folders`: run folders and files (a run's model in the Zoo's layout, its run files and Zoo
  configs, values given as text, the command line that resumes a run);
- :mod:`~sb3_mets.runs.evaluation`: load a model or a planner, fly team episodes, their statistics and files,
  the collision audit;
- :mod:`~sb3_mets.runs.training`: what a training checks before it starts, what runs around ``learn`` (logs,
  stop signals), its callbacks;
- :mod:`~sb3_mets.runs.vec_env`: ``make_vec_env(algo=NAME)``, the VecEnv a registered algorithm learns on;
- :mod:`~sb3_mets.runs.onnx_export`: an actor exported to ONNX; :mod:`~sb3_mets.runs.zoo_plots`: the RL Zoo's plot
  scripts run headless; :mod:`~sb3_mets.runs.threads`: torch threads.

Every expected error is a :class:`~sb3_mets.runs.errors.RunError`. Names are imported on first use, so that
``import sb3_mets.runs`` stays light. The benchmarks live apart, in :mod:`sb3_mets.benchmarks`.
"""

from __future__ import annotations

from sb3_mets.envs.lazy import lazy_attributes
from sb3_mets.runs.errors import RunError

_LAZY = {
    "find_model": "sb3_mets.runs.folders.layout",
    "load_policy": "sb3_mets.runs.evaluation.policies",
    "evaluate_team": "sb3_mets.runs.evaluation.flights",
    "fly": "sb3_mets.runs.evaluation.flights",
    "record_flight": "sb3_mets.runs.evaluation.flights",
    "summarize": "sb3_mets.runs.evaluation.stats",
    "report_lines": "sb3_mets.runs.evaluation.stats",
    "write_evaluation": "sb3_mets.runs.evaluation.stats",
    "make_vec_env": "sb3_mets.runs.vec_env",
}

__getattr__ = lazy_attributes(__name__, _LAZY, globals())

__all__ = ["RunError", *_LAZY]
