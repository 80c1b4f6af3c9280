"""The generalization protocol (docs/usage.md, "Generalization beyond the paper"): ``ego_mappo`` trained with each
seed, then every learner and planner flown on a grid of scenarios, other teams and maps among them.

Each training is a :class:`~sb3_mets.experiments.jobs.TrainJob` into ``out/runs/seed_S/ego_mappo/METS-v1_1`` (the
layout of the paper's protocol, linked as ``out/ego_mappo/METS-v1_S``): finished ones are reused, stopped ones
resumed. The flat-observation learners finished in ``out`` (the paper's protocol's rows) fly the cells their
observation allows (3 UAVs on the 20 × 20 map) and are marked "—" where it does not. Evaluations are cached
(``out/eval``) as the paper's are.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from sb3_mets.cli import CLIError
from sb3_mets.envs.scenarios import scaled_scenario
from sb3_mets.experiments.jobs import TEST_EPISODES, TEST_SEED, EvalJob, TrainJob, layouts_suffix, run_jobs
from sb3_mets.experiments.tables import Table, label, seed_cells
from sb3_mets.runs.folders.files import default_config_path, read_zoo_entry

__all__ = ["GRID", "GRID_METRICS", "run_generalize"]


def _map(side: int) -> dict[str, Any]:
    """A side × side map with the paper's densities of targets and obstacles and its steps per side."""
    return scaled_scenario(side)


#: the grid's cells: name -> the scenario values changed from the default
GRID: dict[str, dict[str, Any]] = {
    "default": {},
    "2 UAVs": {"n_uavs": 2},
    "4 UAVs": {"n_uavs": 4},
    "6 UAVs": {"n_uavs": 6},
    "map 15": _map(15),
    "map 30": _map(30),
    "100 steps": {"max_steps": 100},
    "5 targets": {"n_targets": 5},
    "15 targets": {"n_targets": 15},
    "6 UAVs, map 30": {"n_uavs": 6, **_map(30)},
    "2 UAVs, map 30": {"n_uavs": 2, **_map(30)},
}
#: the tables written, one per metric
GRID_METRICS = {
    "episode_reward": "reward",
    "coverage_rate": "coverage",
    "collisions": "collisions",
    "first_searches": "first searches",
    "searches_again": "re-searches",
}
LEARNER = "ego_mappo"
PLANNER = "greedy_entropy"
#: the flat-observation learners compared where they can fly, when finished in ``out``
COMPARED = ("stee_mappo_masked", "mappo", "ets_mappo")


def _scenario(cell: str) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted(GRID[cell].items()))


def _can_fly(job: TrainJob, cell: str) -> bool:
    """Whether ``job``'s model can act in ``cell``: its observation keeps its shape there."""
    from sb3_mets.common.records.provenance import saved_data, scenario_mismatch

    config = saved_data(job.model_path).get("env_config") or {}
    return scenario_mismatch(config, {**config, **dict(_scenario(cell))}) is None


def run_generalize(
    out: str,
    budget: int | None = None,
    seeds: list[int] | None = None,
    planners: list[str] | None = None,
    episodes: int = TEST_EPISODES,
    eval_seed: int = TEST_SEED,
    workers: int = 1,
    eval_freq: int | None = None,
    eval_episodes: int = 5,
    params: list[str] | None = None,
    report=print,
    train: bool = True,
    latency_calls: int = 300,
) -> dict[str, Any]:
    """Train (or resume) ``ego_mappo`` with ``seeds`` into ``out``, fly every learner and planner on :data:`GRID`,
    write the tables and the figure; returns {"tables", "figures", "failures"}. ``train=False``: no training is
    started or resumed; the tables come from the trainings already finished. The first finished model's decision
    times (Fig. 11's cases inside its ranges) go to ``out/generalize_decision_times.json`` and a figure."""
    from sb3_mets.heuristics import PLANNERS

    seeds = [1, 2, 3] if seeds is None else list(seeds)
    if budget is None:  # the zoo config's
        budget = int(read_zoo_entry(default_config_path(LEARNER), algo=LEARNER)["n_timesteps"])
    planners = [PLANNER, "lawnmower"] if planners is None else list(planners)
    unknown = [p for p in planners if p not in PLANNERS]
    if unknown or not seeds or budget < 1 or episodes < 1:
        raise CLIError(
            f"need planners among {', '.join(PLANNERS)}, at least one seed, budget >= 1 and episodes >= 1 (got "
            f"{planners}, {seeds}, {budget}, {episodes})."
        )
    os.makedirs(out, exist_ok=True)
    freq = eval_freq or max(budget // 20, 1)
    jobs = [TrainJob(LEARNER, s, budget, out, freq, eval_episodes, tuple(params or ())) for s in seeds]
    failures: list[str] = []
    if train:
        report(f"{len(jobs)} trainings of {LEARNER}, {budget} agent-steps each, into {out}/runs")
        _, failures = run_jobs(jobs, workers, None, report)
    jobs = [j for j in jobs if j.is_done_at_budget()]
    for job in jobs:
        job.link_zoo_run()
    learners = {LEARNER: jobs}
    for algo in COMPARED:  # the paper protocol's rows, where they are finished in ``out``
        done = [j for j in (TrainJob(algo, s, 0, out, 0) for s in seeds) if j.is_done()]
        if done:
            learners[algo] = done
    learners = {a: j for a, j in learners.items() if j}
    report(f"finished: {', '.join(f'{a} seeds {[j.seed for j in js]}' for a, js in learners.items()) or 'none'}")
    wanted = {}
    for cell in GRID:
        tests = (_scenario(cell), episodes, eval_seed, out)
        for algo, done in learners.items():
            for job in done:
                if _can_fly(job, cell):
                    wanted[(algo, job.seed, cell)] = EvalJob(algo, job.model_path, job.seed, *tests)
        for planner in planners:
            wanted[(planner, None, cell)] = EvalJob(planner, None, None, *tests)
    report(f"evaluating: {len(wanted)} evaluations of {episodes} episodes from seed {eval_seed} on {len(GRID)} cells")
    _, eval_failures = run_jobs(list(wanted.values()), 1, None, lambda line: None)
    failures += eval_failures
    results = {}
    for key, job in wanted.items():
        try:
            results[key] = job.run()  # cached by the evaluation phase
        except Exception:  # noqa: BLE001 - reported as a failure of the evaluation phase
            continue
    rows, suffix = [*learners, *planners], layouts_suffix(episodes, eval_seed)  # other layouts: tables of their own
    tables = [_metric_table(results, rows, learners, metric, title) for metric, title in GRID_METRICS.items()]
    tables.append(_improvement_table(results, learners, planners, seeds))
    for table in tables:
        table.name += suffix
        table.title += f"; {episodes} layouts from episode seed {eval_seed}" if suffix else ""
    files = [f for t in tables for f in t.write(os.path.join(out, "tables"))]
    figures = []
    try:
        heat_map = os.path.join(out, "figures", f"generalize_reward_difference{suffix}.png")
        figures.append(_heat_map(results, learners, heat_map))
    except Exception as err:  # noqa: BLE001 - the tables are written even if the figure fails
        failures.append(f"figure: {err}")
    if learners.get(LEARNER):
        try:
            from sb3_mets.experiments.figures import plot_decision_times

            model = learners[LEARNER][0]
            rows = _decision_times(out, model.model_path, latency_calls, report)
            title = f"EGO-MAPPO actor (trained, seed {model.seed})"
            figures.append(plot_decision_times(rows, os.path.join(out, "figures", "generalize_decision_time.png"), title))
        except Exception as err:  # noqa: BLE001 - as the heat map
            failures.append(f"decision times: {err}")
    report(f"wrote {len(files)} table files and {len(figures)} figures under {out}")
    for f in failures:
        report(f"  failed: {f}")
    return {"tables": files, "figures": figures, "failures": failures}


def _decision_times(out: str, model_path: str, calls: int, report) -> list[dict[str, Any]]:
    """Fig. 11's cases that the trained model's ranges hold (its own team and map, for a model of one scenario),
    timed on that one model: per UAV, its ``predict``, the exported actor's (with onnxruntime) and the ego
    observation; cached in ``out/generalize_decision_times.json``."""
    from sb3_mets.benchmarks.measure import FIG11_CASES, bench_ego_latency
    from sb3_mets.common.records.provenance import saved_data
    from sb3_mets.envs.scenarios import ScenarioRanges
    from sb3_mets.experiments.paper import decision_times

    data = saved_data(model_path)
    config = data.get("env_config") or {}
    own = {"n_uavs": [config.get("n_uavs", 3)] * 2, "map_side": [(config.get("grid_size") or (20, 20))[0]] * 2}
    ranges = ScenarioRanges.of(data.get("scenario_ranges") or own)
    cases = [
        (u, g)
        for u, g in FIG11_CASES
        if ranges.n_uavs[0] <= u <= ranges.n_uavs[1] and ranges.map_side[0] <= g <= ranges.map_side[1]
    ]

    def time_case(n_uavs: int, grid: int, tmp: str, onnx: bool) -> dict[str, float]:
        decision, observation = bench_ego_latency(n_uavs, grid, calls, tmp, model_path=model_path)
        row = {"ms_per_uav": 1e3 * decision, "obs_ms_per_uav": 1e3 * observation}
        if onnx:
            row["onnx_ms_per_uav"] = 1e3 * bench_ego_latency(n_uavs, grid, calls, tmp, model_path, onnx=True)[0]
        return row

    path = os.path.join(out, "generalize_decision_times.json")
    what = f"timing the trained model's decisions per UAV on {len(cases)} of Fig. 11's cases"
    return decision_times(path, cases, time_case, what, report, model=model_path)


def _metric_table(results, rows, learners, metric: str, title: str) -> Table:
    """One metric over the grid: a learner's mean over its seeds ± the 95% half-width, a planner's mean over its
    episodes; "—" where a learner cannot fly the cell."""
    table = Table(
        f"generalize_{metric}",
        f"Generalization: {title} per cell (learners: mean over seeds ± 95% CI half-width; planners: mean over episodes)",
        ["Algorithms"],
        {cell: cell for cell in GRID},
        note="— : the model cannot fly the cell (its flat observation is sized by the team and the map).",
    )
    for algo in rows:
        cells = {}
        for cell in GRID:
            if algo in learners:
                evals = [results[(algo, j.seed, cell)] for j in learners[algo] if (algo, j.seed, cell) in results]
                if evals:
                    cells[cell] = seed_cells(evals)[metric]
            elif (algo, None, cell) in results:
                cells[cell] = (results[(algo, None, cell)]["summary"][metric]["mean"], None)
        table.add([label(algo)], cells)
    return table


def _improvement_table(results, learners, planners, seeds) -> Table:
    """rliable's probability of improvement of each learner over the greedy planner per cell and over the whole
    grid (every cell's layouts as tasks), with its 95% stratified-bootstrap CI."""
    from sb3_mets.experiments.reliable import get_interval_estimates, probability_of_improvement, score_matrix

    table = Table(
        "generalize_improvement",
        f"Generalization: P(improvement) over {label(PLANNER)} per cell and over the grid (rliable, 95% CI)",
        ["Algorithms"],
        {**{cell: cell for cell in GRID}, "grid": "whole grid"},
        intervals=True,
    )
    if PLANNER not in planners:
        return table
    for algo, done in learners.items():
        pairs, flown = {}, []
        for cell in GRID:
            evals = [results.get((algo, j.seed, cell)) for j in done]
            planner = results.get((PLANNER, None, cell))
            if planner is None or any(e is None for e in evals):
                continue
            pairs[cell] = [score_matrix(evals), score_matrix([planner])]
            flown.append(cell)
        if flown:
            pairs["grid"] = [np.concatenate([pairs[c][i] for c in flown], axis=1) for i in (0, 1)]
        points, intervals = get_interval_estimates(pairs, probability_of_improvement)
        table.add([label(algo)], {k: (float(points[k]), tuple(intervals[k])) for k in points})
    return table


def _heat_map(results, learners, path: str) -> str:
    """The reward difference to the greedy planner per learner and cell (mean over seeds), blank where a learner
    cannot fly."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sb3_mets.common.records.io import atomic_open

    cells = list(GRID)
    diff = np.full((len(learners), len(cells)), np.nan)
    for i, (algo, done) in enumerate(learners.items()):
        for k, cell in enumerate(cells):
            planner = results.get((PLANNER, None, cell))
            evals = [results.get((algo, j.seed, cell)) for j in done]
            if planner is not None and evals and all(e is not None for e in evals):
                mine = np.mean([e["summary"]["episode_reward"]["mean"] for e in evals])
                diff[i, k] = mine - planner["summary"]["episode_reward"]["mean"]
    fig, ax = plt.subplots(figsize=(1.0 * len(cells) + 2, 0.6 * len(learners) + 1.8))
    bound = np.nanmax(np.abs(diff)) if np.isfinite(diff).any() else 1.0
    image = ax.imshow(diff, cmap="RdBu", vmin=-bound, vmax=bound, aspect="auto")
    for (i, k), value in np.ndenumerate(diff):
        dark = np.isfinite(value) and abs(value) > 0.6 * bound
        text = "—" if np.isnan(value) else f"{value:+.1f}"
        ax.text(k, i, text, ha="center", va="center", fontsize=8, color="white" if dark else "black")
    ax.set_xticks(range(len(cells)), cells, rotation=35, ha="right")
    ax.set_yticks(range(len(learners)), [label(a) for a in learners])
    ax.set_title(f"Reward minus {label(PLANNER)}'s, per cell (mean over seeds; — : cannot fly)")
    fig.colorbar(image, ax=ax, label="reward difference")
    fig.tight_layout()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)
    return path
