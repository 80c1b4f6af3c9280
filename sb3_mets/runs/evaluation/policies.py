"""Load a policy by algorithm name: a saved model (checked by :func:`~sb3_mets.common.records.provenance.check_model`,
with its run's scenario) or a planner."""

from __future__ import annotations

import os
import zipfile
from typing import Any

from sb3_mets.algos import ALGOS, PLANNERS, env_needs
from sb3_mets.common.records.provenance import WrongModelError, check_model, scenario_mismatch
from sb3_mets.envs import EnvVersionError, METSConfig
from sb3_mets.envs.scenarios import ScenarioRanges
from sb3_mets.runs.errors import RunError
from sb3_mets.runs.folders.files import read_run_config

__all__ = ["load_policy"]


def load_policy(algo: str, model_path: str | None, env_kwargs: dict[str, Any], seed: int = 0):
    """(policy, env kwargs): a loaded model with its run's scenario, or a planner (``random`` seeded ``seed``).

    :param algo: a learner's name (``sb3_mets.algos.ALGOS``) or a planner's (``PLANNERS``)
    :param model_path: the model ``.zip`` (ignored for a planner)
    :param env_kwargs: scenario values that update the model's own (or, for a planner, the defaults)
    :raises RunError: an unknown name, a missing, wrong or unreadable model, a scenario the model cannot fly
    """
    if algo in PLANNERS:
        config = METSConfig.from_kwargs(**env_kwargs)
        planner = PLANNERS[algo](config, seed=seed) if algo == "random" else PLANNERS[algo](config)
        return planner, env_kwargs
    if algo not in ALGOS:
        raise RunError(f"--algo {algo!r} is unknown; allowed: {', '.join(sorted([*ALGOS, *PLANNERS]))}.")
    if model_path is None or not os.path.isfile(model_path):
        raise RunError(f"No model file {model_path!r}; give --model PATH.zip or -f LOG_FOLDER.")
    run_kwargs = dict(read_run_config(model_path).get("env_kwargs") or {})
    METSConfig.from_kwargs(**{**run_kwargs, **env_kwargs})  # a clear error for a bad value before loading anything
    try:
        check_model(model_path, algo, fix="--algo {made}", require_record=True)
    except (EnvVersionError, WrongModelError) as err:
        raise RunError(str(err)) from err
    try:
        model = ALGOS[algo].load(model_path, device="cpu")
    except (ValueError, KeyError, RuntimeError, EOFError, OSError, TypeError) as err:
        if isinstance(err, TypeError):  # e.g. another learner's policy keywords, in a zip that names no algorithm
            raise RunError(f"{model_path} is not a readable {algo} model (was it made by another algorithm?): {err}") from err
        if isinstance(err, (zipfile.BadZipFile, EOFError, KeyError, OSError)) or "zip" in str(err).lower():
            raise RunError(f"{model_path} is not a readable {algo} model: {err}") from err
        raise
    # the scenario: the one saved in the model (else its run's), updated by the caller's values
    base = getattr(model, "env_config", None) or run_kwargs
    ranges = getattr(model, "scenario_ranges", None) or base.get("scenario_ranges")
    kwargs = {**{k: v for k, v in base.items() if k != "scenario_ranges"}, **env_kwargs, **env_needs(algo)}
    config = METSConfig.from_kwargs(**kwargs)
    message = scenario_mismatch(getattr(model, "env_config", None), kwargs)
    if message is not None:
        raise RunError(f"{model_path}: {message}")
    if ranges is not None and config.scenario_ranges is None:  # trained over ranges: flies one scenario in them
        problem = ScenarioRanges.of(ranges).problem(config)
        if problem is not None:
            raise RunError(f"{model_path}: {problem} (the scenarios it was trained on).")
    return model, kwargs
