"""Runs of a policy on METS-v1: load a model or planner by name and scenario, fly episodes on the batched VecEnv,
summarise their METS metrics (docs/environment.md, "Reward and metrics").

This is the library behind ``enjoy``, ``evaluate``, ``export``, ``demo``, the training's final evaluation, the
evaluation callbacks, Optuna trials and the experiment protocol:

- :func:`load_policy`: a saved model (with its run's scenario) or a planner, by algorithm name;
- :func:`evaluate_team`: team episodes of a policy on a parameter-shared VecEnv (SB3's ``evaluate_policy`` would
  count each team episode once per UAV slot);
- :func:`fly`: ``episodes`` episodes of a scenario, episode i seeded ``seed + i`` (one env copy each, batched);
- :func:`record_flight`: one episode's pictures (an animated GIF, a last-step PNG, snapshots);
- :func:`mean_ci`, :func:`summarize`, :func:`summary_rows`, :func:`report_lines`: the statistics, written once;
- :func:`write_evaluation`: an evaluation as CSV and JSON.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_mets.common.cli import CLIError
from sb3_mets.envs.core import METRIC_KEYS

__all__ = [
    "load_policy",
    "wants_action_masks",
    "evaluate_team",
    "fly",
    "record_flight",
    "pettingzoo_flight",
    "mean_ci",
    "summarize",
    "summary_rows",
    "report_lines",
    "write_evaluation",
]

#: env copies flown at once by :func:`fly` (more episodes go in batches of this many)
MAX_COPIES = 64


# ---------------------------------------------------------------------- policies
def load_policy(algo: str, model_path: str | None, env_kwargs: dict[str, Any], seed: int = 0):
    """(policy, env kwargs): a loaded model with its run's scenario, or a planner (``random`` seeded ``seed``).

    :param algo: a learner's name (``sb3_mets.algos.ALGOS``) or a planner's (``PLANNERS``)
    :param model_path: the model ``.zip`` (ignored for a planner)
    :param env_kwargs: scenario values that update the model's own (or, for a planner, the defaults)
    :raises CLIError: an unknown name, a missing or unreadable model, a scenario the model cannot fly
    """
    from sb3_mets.algos import ALGO_ENV_KWARGS, ALGOS, PLANNERS
    from sb3_mets.common.mets_model import scenario_mismatch
    from sb3_mets.common.run_files import read_run_config
    from sb3_mets.envs import METSConfig

    if algo in PLANNERS:
        config = METSConfig.from_kwargs(**env_kwargs)
        planner = PLANNERS[algo](config, seed=seed) if algo == "random" else PLANNERS[algo](config)
        return planner, env_kwargs
    if algo not in ALGOS:
        raise CLIError(f"--algo {algo!r} is unknown; allowed: {', '.join(sorted([*ALGOS, *PLANNERS]))}.")
    if model_path is None or not os.path.isfile(model_path):
        raise CLIError(f"No model file {model_path!r}; give --model PATH.zip or -f LOG_FOLDER.")
    run_kwargs = dict(read_run_config(model_path).get("env_kwargs") or {})
    METSConfig.from_kwargs(**{**run_kwargs, **env_kwargs})  # a clear error for a bad value before loading anything
    _check_model_record(model_path, algo)
    try:
        model = ALGOS[algo].load(model_path, device="cpu")
    except (ValueError, KeyError, RuntimeError, EOFError, OSError, TypeError) as err:
        import zipfile

        from sb3_mets.envs.registration import EnvVersionError

        if isinstance(err, EnvVersionError):  # a model of a retired env version: the message names it
            raise CLIError(str(err)) from err
        if isinstance(err, TypeError):  # e.g. another learner's policy keywords, in a zip that names no algorithm
            raise CLIError(f"{model_path} is not a readable {algo} model (was it made by another algorithm?): {err}") from err
        if isinstance(err, (zipfile.BadZipFile, EOFError, KeyError, OSError)) or "zip" in str(err).lower():
            raise CLIError(f"{model_path} is not a readable {algo} model: {err}") from err
        raise
    # the scenario: the one saved in the model (else its run's), updated by the caller's values
    base = getattr(model, "env_config", None) or run_kwargs
    kwargs = {**base, **env_kwargs, **{k: v for k, v in ALGO_ENV_KWARGS[algo].items() if v is not None}}
    METSConfig.from_kwargs(**kwargs)
    message = scenario_mismatch(getattr(model, "env_config", None), kwargs)
    if message is not None:
        raise CLIError(f"{model_path}: {message}")
    return model, kwargs


def _check_model_record(model_path: str, algo: str) -> None:
    """Refuse, before unpickling anything, a model made by another sb3_mets algorithm (the message names both) or
    one that records no METS scenario (not saved by sb3_mets: its env version and scenario are unknown)."""
    from sb3_mets.common.mets_model import ALGO_RECORD, _saved_data, wrong_model_problem

    data = _saved_data(model_path)
    problem = wrong_model_problem(data, algo)
    if problem is not None:
        raise CLIError(f"{model_path}: {problem[:-1]} (--algo {data[ALGO_RECORD]}).")
    if data and not data.get("env_config"):
        raise CLIError(
            f"{model_path} records no METS env id or scenario, so its env version is unknown; allowed: a model saved by "
            "sb3_mets.train, or one given its records by sb3_mets.common.mets_model.record_origin(model, algo) before saving."
        )


# ---------------------------------------------------------------------- episodes
def wants_action_masks(policy: Any) -> bool:
    """Whether ``policy.predict`` takes the env's action masks (``action_masks=``): sb3-contrib's MaskablePPO, or a
    MAPPO variant with ``mask_known_obstacles``."""
    import inspect

    flag = getattr(policy, "mask_known_obstacles", None)
    if flag is not None:
        return bool(flag)
    try:
        return "action_masks" in inspect.signature(policy.predict).parameters
    except (TypeError, ValueError):
        return False


def evaluate_team(
    model: Any,
    venv: Any,
    n_episodes: int,
    n_agents: int,
    deterministic: bool = True,
    seed: int | None = None,
    one_per_copy: bool = False,
) -> list[dict[str, float]]:
    """Run ``model.predict`` on ``venv`` until ``n_episodes`` team episodes have ended.

    :param model: anything with SB3's ``predict(obs, state, episode_start, deterministic)``
    :param venv: a METS VecEnv (``make_vec_env``) whose slots come in teams of ``n_agents``
    :param n_episodes: team episodes to collect (the first to end, copies in index order at each step)
    :param n_agents: UAVs per env copy
    :param deterministic: deterministic actions
    :param seed: reseed the env before starting (copy i gets ``seed + i``), for a reproducible evaluation
    :param one_per_copy: collect the first episode of each of the first ``n_episodes`` copies, in copy order
        (with ``seed``: episode i is seeded ``seed + i``)
    :return: the episodes' metrics
    """
    n_copies = venv.num_envs // n_agents
    if n_episodes < 1 or (one_per_copy and n_episodes > n_copies):
        allowed = f"1..{n_copies} (one per env copy)" if one_per_copy else "an integer >= 1"
        raise ValueError(f"n_episodes={n_episodes} is invalid; allowed: {allowed}.")
    if seed is not None:
        venv.seed(seed)
    obs = venv.reset()
    state, starts = None, np.ones(venv.num_envs, dtype=bool)
    ended: dict[int, dict[str, float]] = {}  # order of ending -> metrics, or copy -> metrics (one_per_copy)
    masked = wants_action_masks(model)
    if masked:  # sb3-contrib's reading of a VecEnv's masks (env_method("action_masks")), as MaskablePPO's
        from sb3_contrib.common.maskable.utils import get_action_masks
    while len(ended) < n_episodes:
        masks = {"action_masks": get_action_masks(venv)} if masked else {}
        actions, state = model.predict(obs, state=state, episode_start=starts, deterministic=deterministic, **masks)
        obs, _, dones, infos = venv.step(actions)
        starts = dones
        for c in np.flatnonzero(np.asarray(dones)[::n_agents]):
            key = int(c) if one_per_copy else len(ended)
            if len(ended) < n_episodes and key < n_episodes and key not in ended:
                ended[key] = {k: infos[c * n_agents][k] for k in METRIC_KEYS}
    return [ended[k] for k in sorted(ended)]


def fly(
    policy: Any, env_kwargs: dict[str, Any], episodes: int, seed: int, deterministic: bool = True
) -> list[dict[str, float]]:
    """The metrics of ``episodes`` episodes of the scenario ``env_kwargs`` flown by ``policy`` (a model or planner):
    episode i is seeded ``seed + i``, each on its own copy of the batched VecEnv (up to :data:`MAX_COPIES` at once).
    """
    from sb3_mets.envs import METSConfig, make_vec_env

    if episodes < 1:
        raise ValueError(f"episodes={episodes} is invalid; allowed: an integer >= 1.")
    n_agents = METSConfig.from_kwargs(**env_kwargs).n_uavs
    venv = make_vec_env(min(episodes, MAX_COPIES), monitor=False, **env_kwargs)
    results: list[dict[str, float]] = []
    try:
        while len(results) < episodes:
            n = min(episodes - len(results), MAX_COPIES)
            results += evaluate_team(policy, venv, n, n_agents, deterministic, seed=seed + len(results), one_per_copy=True)
    finally:
        venv.close()
    return results


def _batch(obs: dict, agents: list[str]):
    first = obs[agents[0]]
    if isinstance(first, dict):
        return {k: np.stack([obs[a][k] for a in agents]) for k in first}
    return np.stack([obs[a] for a in agents])


def pettingzoo_flight(policy: Any, env: Any, seed: int, deterministic: bool = True):
    """Fly one episode of the PettingZoo env ``env`` (reset with ``seed``) with ``policy``, yielding after the reset
    (None) and after each step (the UAVs' actions, (n_uavs,), and the observation batch they were chosen on): the
    caller reads the env between steps. A recurrent policy carries its state; one that takes action masks
    (:func:`wants_action_masks`) gets the env's."""
    obs, _ = env.reset(seed=seed)
    agents = list(env.possible_agents)
    masked, state, starts = wants_action_masks(policy), None, np.ones(len(agents), dtype=bool)
    yield None
    while env.agents:
        masks = {"action_masks": env.action_masks()} if masked else {}
        batch = _batch(obs, agents)
        actions, state = policy.predict(batch, state=state, episode_start=starts, deterministic=deterministic, **masks)
        actions = np.asarray(actions).reshape(-1)
        starts = np.zeros(len(agents), dtype=bool)
        obs, _, _, _, _ = env.step(dict(zip(agents, actions.tolist())))
        yield actions, batch


def record_flight(
    policy: Any,
    env_kwargs: dict[str, Any],
    seed: int,
    deterministic: bool = True,
    gif: str | None = None,
    fps: int = 5,
    picture: str | None = None,
    steps: Sequence[int] | None = None,
) -> dict[int, np.ndarray]:
    """Fly one episode (seeded ``seed``) and draw it: every frame to the animated ``gif`` (the reset picture, then
    one per step), the last one to ``picture`` (PNG). Returns the frames after the given ``steps`` (step 0: the
    reset), all of them when None. The PettingZoo env draws it: the batched VecEnv resets a copy as its episode
    ends, before its last step could be drawn."""
    from sb3_mets.envs import mets_v1

    env = mets_v1.parallel_env(render_mode="rgb_array", **env_kwargs)
    wanted = None if steps is None else {s for s in steps if s <= env.config.max_steps}
    frames: list[np.ndarray] = []
    kept: dict[int, np.ndarray] = {}
    for t, _ in enumerate(pettingzoo_flight(policy, env, seed, deterministic)):  # t = 0: the reset
        frames.append(env.render())
        if wanted is None or t in wanted:
            kept[t] = frames[-1]
        if wanted is not None and not (gif or picture) and t >= max(wanted, default=0):
            break
    env.close()
    if picture:
        import matplotlib.image

        os.makedirs(os.path.dirname(os.path.abspath(picture)), exist_ok=True)
        matplotlib.image.imsave(picture, frames[-1])
    if gif:
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        os.makedirs(os.path.dirname(os.path.abspath(gif)), exist_ok=True)
        images[0].save(gif, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return kept


# ---------------------------------------------------------------------- statistics
def _t95(n: int) -> float:
    """Student-t 97.5% quantile for n - 1 degrees of freedom (a table: no SciPy needed for this one number)."""
    table = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}
    df = n - 1
    if df < 1:
        return math.nan
    if df in table:
        return table[df]
    return 1.96 + 2.4 / df  # within 0.3% of the exact quantile for df > 10


def mean_ci(values) -> tuple[float, float, float]:
    """(mean, std, 95% half-width of the mean) of ``values`` (std with n - 1; NaN half-width for one value)."""
    v = np.asarray(values, dtype=float)
    n = len(v)
    std = float(v.std(ddof=1)) if n > 1 else 0.0
    return float(v.mean()), std, (_t95(n) * std / math.sqrt(n)) if n > 1 else math.nan


def summary_rows(results: list[dict[str, float]]) -> list[dict[str, Any]]:
    """One row per METS metric: ``metric``, ``mean``, ``std`` (n - 1), ``ci95`` (half-width of the mean), ``episodes``."""
    rows = []
    for k in METRIC_KEYS:
        mean, std, ci = mean_ci([r[k] for r in results])
        rows.append({"metric": k, "mean": mean, "std": std, "ci95": ci, "episodes": len(results)})
    return rows


def summarize(results: list[dict[str, float]]) -> dict[str, tuple[float, float]]:
    """Mean and standard deviation (n - 1) of each metric."""
    return {r["metric"]: (r["mean"], r["std"]) for r in summary_rows(results)}


def report_lines(results: list[dict[str, float]], episodes: bool = True, ci: bool = False) -> list[str]:
    """Printable lines: (with ``episodes``) one per episode with its metrics and a ``mean ± std:`` heading, then each
    metric's mean ± std (with ``ci``: and the 95% half-width of the mean)."""

    def fmt(v) -> str:
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    lines = []
    if episodes:
        lines += [
            f"  episode {i + 1:3d}  " + "  ".join(f"{k} {fmt(r[k])}" for k in METRIC_KEYS) for i, r in enumerate(results)
        ]
        lines.append("mean ± std:")
    for row in summary_rows(results):
        line = f"  {row['metric']:19s} {row['mean']:9.3f} ± "
        lines.append(line + (f"{row['std']:7.3f}   (± {row['ci95']:.3f})" if ci else f"{row['std']:.3f}"))
    return lines


#: the columns of an evaluation's summary CSV
SUMMARY_FIELDS = ["metric", "mean", "std", "ci95", "episodes"]


def write_evaluation(prefix: str, results: list[dict], meta: dict[str, Any]) -> list[str]:
    """Write ``prefix``.csv, ``prefix``_episodes.csv and ``prefix``.json (atomically); returns their paths."""
    from sb3_mets.common.io import write_csv, write_json

    summary = summary_rows(results)
    paths = [f"{prefix}.csv", f"{prefix}_episodes.csv", f"{prefix}.json"]
    write_csv(paths[0], summary, SUMMARY_FIELDS)
    episodes = [
        {"episode": i, "seed": meta["seed"] + i, **{k: float(r[k]) for k in METRIC_KEYS}} for i, r in enumerate(results)
    ]
    write_csv(paths[1], episodes, ["episode", "seed", *METRIC_KEYS])
    data = {**meta, "summary": {r["metric"]: {k: r[k] for k in ("mean", "std", "ci95")} for r in summary}}
    data["per_episode"] = episodes
    write_json(paths[2], _json_safe(data))
    return paths


def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (np.floating, np.integer)):
        return _json_safe(x.item())
    return x
