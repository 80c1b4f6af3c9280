"""The paper's protocol (docs/environment.md, "Protocol") as one run: trainings, evaluations, Tables 2–6, Figures 8–12,
a report.

Every algorithm is trained with every seed (``TrainJob``: finished trainings are reused); every seed's model
is tested over ``episodes`` episodes on the default scenario (Table 2, the ablation Table 6) and on the
generalization scenarios (Table 3: max_steps 50/60/80/100; Table 4: n_targets 5/10/15); the tables are laid
out by :mod:`sb3_mets.experiments.paper_tables`. Evaluations are cached (``out/eval/*.json``), so a resumed
run only computes what is missing.
"""

from __future__ import annotations

import calendar
import importlib.util
import json
import math
import os
import tempfile
import time
from collections.abc import Callable
from typing import Any

from sb3_mets.cli import CLIError
from sb3_mets.common.records.io import append_json, read_json_list, write_json, write_text
from sb3_mets.envs import METSConfig
from sb3_mets.experiments.figures import FIG9_METRICS, plot_curves, plot_decision_times, plot_snapshots
from sb3_mets.experiments.jobs import TEST_EPISODES, TEST_SEED, TrainJob, file_sha256, run_jobs
from sb3_mets.experiments.paper_tables import Evaluations, paper_tables
from sb3_mets.experiments.tables import Table, label, labels

__all__ = ["PAPER_ALGOS", "ABLATION_ALGOS", "DEFAULT_ALGOS", "run_paper"]

#: Table 2's rows, in the paper's order
PAPER_ALGOS = ["iql", "qmix", "maddpg", "matd3", "mappo", "ets_mappo"]
#: Table 5's and 6's rows (the paper's Table 6 order)
ABLATION_ALGOS = ["mappo", "stee_mappo", "gcla_mappo", "ets_mappo"]
DEFAULT_ALGOS = [*PAPER_ALGOS, "stee_mappo", "gcla_mappo"]
PLANNER_ORDER = ["random", "lawnmower", "greedy_entropy"]


def run_paper(
    out: str,
    budget: int = 6_000_000,
    seeds: list[int] | None = None,
    algos: list[str] | None = None,
    planners: list[str] | None = None,
    episodes: int = TEST_EPISODES,
    eval_seed: int = TEST_SEED,
    workers: int = 1,
    eval_freq: int | None = None,
    eval_episodes: int = 5,
    params: list[str] | None = None,
    latency_calls: int = 300,
    report: Callable[[str], None] = print,
    ray_address: str | None = None,
    ray_cpus: float = 1.0,
    ray_gpus: float = 0.0,
    retries: int = 2,
    train: bool = True,
) -> dict[str, Any]:
    """Run (or resume) the protocol into ``out``; returns {"tables", "figures", "failures"}. With
    ``ray_address`` every training and evaluation is a Ray task (``ray_cpus``/``ray_gpus`` each, retried
    ``retries`` times). ``train=False``: no training is started or resumed; the tables and figures are made
    from the trainings already finished (where a protocol stands while its trainings go on elsewhere).
    ``algos=None``: the paper's learners (``DEFAULT_ALGOS``), and every other learner with finished trainings of
    this budget in ``out`` (trained there with ``--algos``) as extra rows of Tables 2–4."""
    from sb3_mets.algos import ALGOS, PLANNERS

    seeds = [1, 2, 3] if seeds is None else list(seeds)
    others = algos is None  # the paper's rows: other learners finished in ``out`` become extra rows of Tables 2–4
    algos = list(DEFAULT_ALGOS if algos is None else algos)
    planners = list(PLANNER_ORDER if planners is None else planners)
    unknown = [a for a in algos if a not in ALGOS] + [p for p in planners if p not in PLANNERS]
    if unknown:
        raise CLIError(
            f"unknown algorithm(s) {unknown}; allowed: {', '.join(sorted(ALGOS))}; planners: {', '.join(PLANNERS)}."
        )
    if not seeds or budget < 1 or episodes < 1:
        raise CLIError(f"need at least one seed, budget >= 1 and episodes >= 1 (got {seeds}, {budget}, {episodes}).")
    os.makedirs(out, exist_ok=True)
    if train:  # the trainings' settings; a run without training leaves them as the trainings were started
        _record_settings(out, budget, seeds, algos, planners, episodes, eval_seed, params or [])
    freq = eval_freq or max(budget // 10, 1)
    jobs = [TrainJob(a, s, budget, out, freq, eval_episodes, tuple(params or ())) for s in seeds for a in algos]
    report(f"{len(jobs)} trainings of {budget} agent-steps ({len(algos)} algorithms × seeds {seeds}) into {out}/runs")
    ray_kw = {"cpus": ray_cpus, "gpus": ray_gpus, "retries": retries} if ray_address else {}
    if train:
        started = time.time()
        try:
            _, failures = run_jobs(jobs, workers, ray_address, report, **ray_kw)
        finally:  # a stopped run's training phase counts too
            _record_training_phase(out, started, workers, ray_address, algos)
    else:
        failures, unfinished = [], []
        for job in jobs:
            if job.is_done_at_budget():
                job.link_zoo_run()
            else:
                unfinished.append(f"{job.algo} seed {job.seed}")
        report(f"no training (--no-train); not finished (at this budget), left out: {', '.join(unfinished) or 'none'}")
    done = {a: [j for j in jobs if j.algo == a and j.is_done_at_budget()] for a in algos}
    if others:
        done |= _other_learners(out, algos, seeds, budget, freq, eval_episodes, tuple(params or ()))
    ev = Evaluations(done, seeds, episodes, eval_seed, out)
    learned = [a for a in algos if ev.first(a) is not None]
    extra = [a for a in done if a not in algos and ev.first(a) is not None]
    # every evaluation the tables need, run first (in parallel on Ray), then read back from their files
    wanted = ev.wanted(learned, planners, extra)
    report(f"evaluating: {len(wanted)} evaluations of {episodes} episodes from seed {eval_seed}")
    _, eval_failures = run_jobs(wanted, 1, ray_address, lambda line: None, **ray_kw)
    failures += eval_failures
    order = [a for a in PAPER_ALGOS if a in learned] + [a for a in learned if a not in PAPER_ALGOS]
    abl = [a for a in ABLATION_ALGOS if a in learned]
    if extra:
        report(f"extra rows of Tables 2–4, trained into {out} beside the protocol: {', '.join(extra)}")
    reliable, profile = _reliable(ev, [*order, *extra], planners, out, failures, report)
    tables = [*paper_tables(ev, order, abl, planners, extra), *reliable, _training_times(order, done, budget, out)]
    files = [f for t in tables for f in t.write(os.path.join(out, "tables"))]
    figures = _figures(out, ev, order, abl, budget, latency_calls, failures, report) + profile
    _write_report(out, tables, figures, failures, budget, seeds, params)
    report(f"wrote {len(files)} table files and {len(figures)} figures under {out}; report: {out}/report.md")
    for f in failures:
        report(f"  failed: {f}")
    return {"tables": files, "figures": figures, "failures": failures}


def _record_settings(out: str, budget: int, seeds, algos, planners, episodes: int, eval_seed: int, params) -> None:
    """``out/protocol.json``: the settings its trainings were started with. A run that trains other algorithms or
    seeds into the same folder with the same budget and ``-params`` adds its own to the lists (the folder then
    holds them all); any other change starts the record afresh."""
    path = os.path.join(out, "protocol.json")
    settings = {"budget": budget, "seeds": list(seeds), "algos": list(algos), "planners": list(planners)}
    settings |= {"episodes": episodes, "eval_seed": eval_seed, "params": list(params)}
    try:
        with open(path) as f:
            old = json.load(f)
    except (OSError, ValueError):
        old = {}
    if old.get("budget") == budget and old.get("params") == settings["params"]:
        settings["algos"] = list(dict.fromkeys([*old.get("algos", []), *algos]))  # in order, each once
        settings["seeds"] = sorted({*old.get("seeds", []), *seeds})
    write_json(path, settings)


def _other_learners(out, algos, seeds, budget, eval_freq, eval_episodes, params) -> dict[str, list[TrainJob]]:
    """The finished trainings in ``out`` of learners other than ``algos`` with the same budget (a run of the
    protocol with ``--algos ippo ...`` into the same folder), by algorithm."""
    from sb3_mets.algos import ALGOS

    found = {}
    for algo in sorted(set(ALGOS) - set(algos)):
        jobs = [TrainJob(algo, s, budget, out, eval_freq, eval_episodes, params) for s in seeds]
        jobs = [j for j in jobs if j.is_done_at_budget()]
        if jobs:
            found[algo] = jobs
    return found


#: each run's training phase (``--workers``, start, wall time), appended by every run that trains
PROTOCOL_RUNS = "protocol_runs.json"


def _record_training_phase(out: str, started: float, workers: int, ray_address: str | None, algos: list[str]) -> None:
    """Append this run's training phase to ``out/protocol_runs.json``: the protocol's own wall time, which its
    trainings' times (run side by side) do not give."""
    started_at = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started))
    entry = {"started": started_at, "seconds": time.time() - started, "workers": workers, "ray": ray_address, "algos": algos}
    append_json(os.path.join(out, PROTOCOL_RUNS), entry)


def _protocol_runs(out: str) -> list[dict[str, Any]]:
    return read_json_list(os.path.join(out, PROTOCOL_RUNS))


def _wall_seconds(runs: list[dict[str, Any]]) -> float:
    """The time covered by the runs' training phases: their union, so that two runs of the command that
    trained at the same time (two shells, two machines on one folder) count once."""
    starts = [calendar.timegm(time.strptime(r["started"], "%Y-%m-%dT%H:%M:%SZ")) for r in runs]
    spans = sorted((start, start + r["seconds"]) for start, r in zip(starts, runs))
    total, end = 0.0, -math.inf
    for a, b in spans:
        total += max(0.0, b - max(a, end))
        end = max(end, b)
    return total


def _training_times(order: list[str], done: dict[str, list[TrainJob]], budget: int, out: str) -> Table:
    """The protocol's cost from its own timing: each training's wall time (its attempts' sum, ``done.json``) and
    throughput, their total (one training at a time), and the protocol's wall time: the time its runs' training
    phases cover (``protocol_runs.json``; with ``--workers`` W about the total over W)."""
    # the runs that trained these rows (a run of ``--algos ippo`` alone into the folder is not the protocol's)
    runs = [r for r in _protocol_runs(out) if not r.get("algos") or set(r["algos"]) & set(order)]
    table = Table(
        "training_time",
        f"Training cost: wall time of each training ({budget} agent-steps; interrupted and resumed attempts summed)",
        ["Algorithms", "Seed"],
        {"minutes": "minutes", "agent_steps_per_s": "agent-steps/s"},
        note=(
            f"The protocol's wall time: the time covered by the training phases recorded in `{PROTOCOL_RUNS}` "
            f"(runs of the command: {len(runs)}; workers: {sorted({r['workers'] for r in runs})}), a stopped and "
            "resumed protocol counted for the time it ran, runs at the same time once."
            if runs
            else ""
        ),
    )
    total = 0.0
    for a in order:
        for job in sorted(done[a], key=lambda j: j.seed):
            with open(os.path.join(job.run_dir, "done.json")) as f:
                seconds = float(json.load(f)["seconds"])
            total += seconds
            table.add([label(a), job.seed], {"minutes": (seconds / 60, None), "agent_steps_per_s": (budget / seconds, None)})
    table.add(["all trainings", "—"], {"minutes": (total / 60, None)})
    if runs:
        table.add(["the protocol's wall time", "—"], {"minutes": (_wall_seconds(runs) / 60, None)})
    return table


def _reliable(ev: Evaluations, rows, planners, out, failures, report) -> tuple[list[Table], list[str]]:
    """Table 2's rows in reliable statistics (:mod:`sb3_mets.experiments.reliable`): the table ``table2_rliable``
    and the figure ``performance_profile.png``; none without rliable (a line says which extra to install)."""
    try:
        from sb3_mets.experiments.reliable import paper_reliable

        return paper_reliable(ev, rows, planners, out)
    except ImportError as err:
        report(f"no table2_rliable: {err}")
    except Exception as err:  # noqa: BLE001 - the other tables are written even if this one fails
        failures.append(f"table2_rliable: {err}")
    return [], []


def _figures(out, ev: Evaluations, order, abl, budget, latency_calls, failures, report) -> list[str]:
    from sb3_mets.runs.evaluation.policies import load_policy

    folder = os.path.join(out, "figures")
    env_steps = budget // METSConfig().n_uavs  # the protocol trains on the default scenario
    runs = {a: [j.run_dir for j in ev.done[a]] for a in order}
    figs = []
    try:
        figs.append(
            plot_curves(
                runs, {"episode_reward": "average reward"}, env_steps, os.path.join(folder, "fig8_reward.png"), labels()
            )
        )
        figs.append(plot_curves(runs, FIG9_METRICS, env_steps, os.path.join(folder, "fig9_metrics.png"), labels()))
        ablation = {a: runs[a] for a in abl}
        figs.append(
            plot_curves(
                ablation,
                {"episode_reward": "average reward (ablation)"},
                env_steps,
                os.path.join(folder, "fig12_ablation_reward.png"),
                labels(),
            )
        )
        shown = "ets_mappo" if "ets_mappo" in order else (order[0] if order else None)
        job = ev.first(shown) if shown is not None else None
        if job is not None:
            policy, env_kwargs = load_policy(shown, job.model_path, {})
            title = f"{label(shown)}, seed-{ev.seeds[0]} model, episode seed {ev.eval_seed}"
            path = os.path.join(folder, "fig10_snapshots.png")
            figs.append(plot_snapshots(policy, env_kwargs, ev.eval_seed, path, title=title))
        figs.append(
            plot_decision_times(_decision_times(out, latency_calls, report), os.path.join(folder, "fig11_decision_time.png"))
        )
    except Exception as err:  # noqa: BLE001 - the tables are written even if a figure fails
        failures.append(f"figures: {err}")
    return figs


def decision_times(path: str, cases, time_case: Callable, what: str, report, model: str | None = None) -> list[dict[str, Any]]:
    """Decision time per UAV on ``cases`` ((UAVs, map side) pairs), cached in ``path``: each case's row is
    ``{"n_uavs", "grid"}`` and what ``time_case(n_uavs, grid, tmpdir, onnx)`` measures (ms), ``onnx`` telling
    whether onnxruntime is installed (the deploy extra), so that the exported actor is timed too. With a trained
    ``model`` timed, each row keeps its SHA-256 and the cache serves that model only (another one is timed again)."""
    digest = {"model_sha256": file_sha256(model)} if model is not None else {}
    if os.path.isfile(path):
        with open(path) as f:
            rows = json.load(f)
        if all(row.get("model_sha256") == digest.get("model_sha256") for row in rows):
            return rows
    report(what)
    onnx = importlib.util.find_spec("onnxruntime") is not None
    with tempfile.TemporaryDirectory() as tmp:
        rows = [{"n_uavs": n_uavs, "grid": grid, **time_case(n_uavs, grid, tmp, onnx), **digest} for n_uavs, grid in cases]
    write_json(path, rows)
    return rows


def _decision_times(out: str, calls: int, report) -> list[dict[str, Any]]:
    """Fig. 11 (cached in ``out/decision_times.json``): ETS-MAPPO actors on each of its cases, one UAV's
    observation in, its action out (as the benchmark): the SB3 model's ``predict`` and, with onnxruntime
    installed, the exported actor's."""
    from sb3_mets.benchmarks.measure import FIG11_CASES, bench_latency

    def time_case(n_uavs: int, grid: int, tmp: str, onnx: bool) -> dict[str, float]:
        row = {"ms_per_uav": 1e3 * bench_latency(n_uavs, grid, calls, tmp)}
        if onnx:
            row["onnx_ms_per_uav"] = 1e3 * bench_latency(n_uavs, grid, calls, tmp, onnx=True)
        return row

    path = os.path.join(out, "decision_times.json")
    return decision_times(path, FIG11_CASES, time_case, "timing decisions per UAV (Fig. 11)", report)


def _write_report(out, tables, figures, failures, budget, seeds, params=None) -> None:
    from sb3_mets.benchmarks.measure import machine_info

    info = machine_info()
    lines = [
        "# The paper's protocol: results",
        "",
        f"Budget {budget} agent-steps ({budget // 3} env steps with 3 UAVs) per training, seeds {seeds}.",
    ]
    if params:  # the rows are then not the zoo configs' alone: say so beside every table
        lines.append(f"Every training also had `-params {' '.join(params)}` (beside its zoo config).")
    lines += [f"Machine: {json.dumps(info)}", ""]
    for t in tables:
        lines += [t.markdown(), ""]
    lines += ["## Figures", ""] + [f"![{os.path.basename(f)}](figures/{os.path.basename(f)})" for f in figures]
    if failures:
        lines += ["", "## Failures", ""] + [f"- {f}" for f in failures]
    write_text(os.path.join(out, "report.md"), "\n".join(lines) + "\n")
