"""Benchmarks: ``python -m sb3_mets.benchmark env|train|latency|all [--json out.json]``.

``env``: agent-steps per second of random rollouts on the default METS-v1 scenario, for the PettingZoo env
alone, the SuperSuit VecEnv (1, 16, 64 copies) and the native VecEnv (1, 16, 64, 256 copies), with the
native VecEnv's resident memory at 256 copies (1 core).
``train``: training agent-steps per second of ``--algo`` (default: mappo and ets_mappo) with the default
zoo config, collection and updates together (2 cores, ``--num-threads`` torch threads: train's default).
``busy``: ets_mappo's training agent-steps per second with the default torch threads and with torch's own
(one per core), quiet and beside one other busy process, in one run (2 cores; asked by name).
``grid``: wall time of 4 equal tiny trainings as tasks of a local Ray with 1 and with 2 workers (2 cores).
``soak``: 10,000 random episodes on the native VecEnv, resident memory sampled along the way (it must stay flat).
``latency``: decision time per UAV of a saved and loaded ETS-MAPPO actor, observation in, action out, for 3 to
10 UAVs and growing maps (the paper's Fig. 11), one UAV deciding alone (1 core): with SB3 (``predict``) and
with the exported ONNX actor (``sb3_mets.deploy.OnnxActor``, when onnxruntime is installed).
Each figure is the median of ``--repeats`` timed runs, printed beside the core count and library versions.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from sb3_mets.cli import TORCH_THREADS, ArgumentParser, StoreDict, parse_policy_kwargs, set_torch_threads
from sb3_mets.runs.measure import bench_latency, machine_info


def _pin(cores: int) -> str:
    try:
        available = sorted(range(os.cpu_count() or 1))
        os.sched_setaffinity(0, set(available[:cores]))
        return f"pinned to core(s) {sorted(os.sched_getaffinity(0))}"
    except (AttributeError, OSError):
        return "not pinned (no sched_setaffinity here)"


def _median_rate(run_once: Callable[[], tuple[int, float]], repeats: int) -> tuple[float, list[float]]:
    rates = []
    for _ in range(repeats):
        n, dt = run_once()
        rates.append(n / dt)
    return statistics.median(rates), rates


def bench_pettingzoo(env_kwargs: dict, seconds: float, repeats: int, seed: int = 0) -> tuple[float, list[float]]:
    from sb3_mets.envs import mets_v1

    env = mets_v1.parallel_env(**env_kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    agents = env.possible_agents
    # actions drawn ahead of time, so that the figure is the env's, not the generator's
    plan = [dict(zip(agents, row.tolist())) for row in rng.integers(0, env.action_space(agents[0]).n, (4096, len(agents)))]

    def run_once():
        n, k, t0 = 0, 0, time.perf_counter()
        while True:
            for _ in range(200):
                if not env.agents:
                    env.reset()
                env.step(plan[k % 4096])
                k += 1
            n += 200 * len(agents)
            dt = time.perf_counter() - t0
            if dt >= seconds:
                return n, dt

    run_once()  # warm-up
    return _median_rate(run_once, repeats)


def bench_vec_env(make: Callable[[], Any], seconds: float, repeats: int, seed: int = 0) -> tuple[float, list[float]]:
    venv = make()
    venv.reset()
    rng = np.random.default_rng(seed)
    plan = rng.integers(0, venv.action_space.n, (256, venv.num_envs))

    def run_once():
        n, k, t0 = 0, 0, time.perf_counter()
        while True:
            for _ in range(20):
                venv.step(plan[k % 256])
                k += 1
            n += 20 * venv.num_envs
            dt = time.perf_counter() - t0
            if dt >= seconds:
                return n, dt

    run_once()
    result = _median_rate(run_once, repeats)
    venv.close()
    return result


def _rss_mb() -> float:
    try:
        with open(f"/proc/{os.getpid()}/status") as f:
            return int(f.read().split("VmRSS:")[1].split()[0]) / 1024
    except (OSError, IndexError, ValueError):
        return float("nan")


def run_env_benchmarks(env_kwargs: dict, seconds: float, repeats: int) -> list[dict[str, Any]]:
    from sb3_mets.envs import make_vec_env

    rows = []
    median, rates = bench_pettingzoo(env_kwargs, seconds, repeats)
    rows.append({"benchmark": "env", "path": "pettingzoo", "copies": 1, "agent_steps_per_s": median, "repeats": rates})
    _print_row(rows[-1])
    for kind, copies_list in (("supersuit", (1, 16, 64)), ("native", (1, 16, 64, 256))):
        for copies in copies_list:
            median, rates = bench_vec_env(
                lambda c=copies, k=kind: make_vec_env(c, seed=0, vec_env=k, **env_kwargs), seconds, repeats
            )
            row = {"benchmark": "env", "path": kind, "copies": copies, "agent_steps_per_s": median, "repeats": rates}
            if kind == "native" and copies == 256:
                row.update(_native_memory(copies, env_kwargs))
            rows.append(row)
            _print_row(row)
    speed = {(r["path"], r["copies"]): r["agent_steps_per_s"] for r in rows}
    print(f"  native / supersuit at 64 copies: {speed[('native', 64)] / speed[('supersuit', 64)]:.1f}x")
    big = rows[-1]
    print(
        f"  resident memory, fresh process, native VecEnv at 256 copies after 1,000 steps: {big['rss_mb']:.0f} MB, "
        f"of which {big['rss_imports_mb']:.0f} MB before it was made (Python, NumPy and SB3, which imports torch): "
        f"the VecEnv itself {big['rss_mb'] - big['rss_imports_mb']:.0f} MB"
    )
    print(
        f"  the same env without SB3 (METSBatchEnv, no torch), fresh process, 256 copies after 1,000 steps: "
        f"{big['rss_batch_mb']:.0f} MB"
    )
    return rows


_MEMORY_PROBE = """
import json, os, sys, numpy as np
import sb3_mets.envs
def _rss_mb():  # as sb3_mets.benchmark's, which this probe does not import (it imports SB3)
    with open(f"/proc/{os.getpid()}/status") as f:
        return int(f.read().split("VmRSS:")[1].split()[0]) / 1024
kind = getattr(sb3_mets.envs, "METSVecEnv" if sys.argv[3] == "sb3" else "METSBatchEnv")  # imports what it needs
before = _rss_mb()
venv = kind(int(sys.argv[1]), seed=0, **json.loads(sys.argv[2]))
venv.reset()
actions = np.random.default_rng(0).integers(0, venv.action_space.n, (64, venv.num_envs))
for i in range(1000):
    venv.step(actions[i % 64])
print(json.dumps({"rss_imports_mb": before, "rss_mb": _rss_mb()}))
"""


def _native_memory(copies: int, env_kwargs: dict) -> dict[str, float]:
    """Resident memory of a fresh process running the native VecEnv (SB3's ``METSVecEnv``, ``rss_mb``, of which
    ``rss_imports_mb`` before it was made) and of one running the same env without SB3 (``METSBatchEnv``,
    ``rss_batch_mb``: no torch)."""
    import subprocess

    def probe(kind: str) -> dict[str, float]:
        args = [sys.executable, "-c", _MEMORY_PROBE, str(copies), json.dumps(env_kwargs), kind]
        return json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1])

    sb3, batch = probe("sb3"), probe("batch")
    return {**sb3, "rss_batch_mb": batch["rss_mb"], "rss_batch_imports_mb": batch["rss_imports_mb"]}


def _print_row(row: dict[str, Any]) -> None:
    spread = f"(min {min(row['repeats']):,.0f}, max {max(row['repeats']):,.0f})"
    print(
        f"  {row['path']:20s} copies {row['copies']:4d}   {row['agent_steps_per_s']:12,.0f} agent-steps/s   {spread}",
        flush=True,
    )


def _zoo_hyperparams(algo: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The algorithm's METS-v1 zoo config, ``overrides`` (``-params``) over it, as ``train`` reads them."""
    from sb3_mets.runs.files import default_config_path, read_zoo_entry

    hp = read_zoo_entry(default_config_path(algo), "METS-v1", algo)
    hp.update(overrides or {})
    for key in ("n_timesteps",):
        hp.pop(key, None)
    if isinstance(hp.get("policy_kwargs"), str):  # the Zoo's convention for policy_kwargs strings, read as the CLI does
        hp["policy_kwargs"] = parse_policy_kwargs(hp["policy_kwargs"])
    return hp


def bench_train(
    algo: str,
    repeats: int,
    rollouts: int = 2,
    vec_env: str = "native",
    parts: list | None = None,
    hyperparams: dict[str, Any] | None = None,
) -> tuple[float, list[float]]:
    """Agent-steps/s of ``learn()`` with the default zoo config: ``rollouts`` rollouts per repeat (on-policy), or
    as many agent-steps of learning after a short warm-up that fills the replay (off-policy: the random
    warm-up steps of ``learning_starts`` are not timed). ``parts``, when given, receives per timed run
    ``(seconds, seconds in the VecEnv's step)``: what the env costs against the learner. One untimed run
    first warms up. ``hyperparams`` go over the zoo config."""
    runs = _alternating_train_runs(algo, repeats, rollouts, (vec_env,), hyperparams)[vec_env]
    if parts is not None:
        parts.extend((seconds, env_seconds) for _, seconds, env_seconds in runs)
    rates = [run[0] for run in runs]
    return statistics.median(rates), rates


def _alternating_train_runs(
    algo: str, repeats: int, rollouts: int, kinds: tuple[str, ...], hyperparams: dict[str, Any] | None = None
) -> dict[str, list[tuple[float, float, float]]]:
    """``_train_run`` for each VecEnv kind in turn: a warm-up run of each (untimed), then ``repeats`` rounds of
    one run of each, so that a drift of the machine's speed touches every kind alike."""
    runs: dict[str, list[tuple[float, float, float]]] = {kind: [] for kind in kinds}
    for r in range(repeats + 1):
        for kind in kinds:
            run = _train_run(algo, r, rollouts, kind, hyperparams)
            if r:
                runs[kind].append(run)
    return runs


def _train_run(
    algo: str, seed: int, rollouts: int, vec_env: str, hyperparams: dict[str, Any] | None = None
) -> tuple[float, float, float]:
    """One timed ``learn()`` (see ``bench_train``): (agent-steps/s, seconds, seconds in the VecEnv's step)."""
    from sb3_mets.algos import ALGOS
    from sb3_mets.runs.vec_env import make_vec_env

    hp = _zoo_hyperparams(algo, hyperparams)
    n_envs = hp.pop("n_envs", 1)
    venv = make_vec_env(n_envs, seed=seed, vec_env=vec_env, algo=algo, **(hp.pop("env_kwargs", None) or {}))
    policy = hp.pop("policy")
    off_policy = "learning_starts" in hp
    if off_policy:
        hp["learning_starts"] = 100 * venv.num_envs  # 100 VecEnv steps of warm-up
    model = ALGOS[algo](policy, venv, seed=seed, **hp)
    steps = rollouts * 200 * venv.num_envs if off_policy else rollouts * model.n_steps * venv.num_envs
    if off_policy:
        model.learn(hp["learning_starts"])
    start = model.num_timesteps
    env_seconds = _time_env_steps(model.env)
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=not off_policy)
    dt = time.perf_counter() - t0
    venv.close()
    return (model.num_timesteps - start) / dt, dt, env_seconds[0]


def _time_env_steps(venv) -> list[float]:
    """Accumulate the seconds spent in ``venv.step`` from now on (into the returned one-element list)."""
    spent = [0.0]
    step = venv.step

    def timed_step(actions):
        t0 = time.perf_counter()
        try:
            return step(actions)
        finally:
            spent[0] += time.perf_counter() - t0

    venv.step = timed_step
    return spent


def run_train_benchmarks(
    env_kwargs: dict, seconds: float, repeats: int, algos=("mappo", "ets_mappo"), hyperparams: dict | None = None
) -> list[dict]:
    """Each algorithm with the SuperSuit and the native VecEnv, their runs alternating (a warm-up run of each,
    then one timed run of each per repeat), so that a drift of the machine's speed during the benchmark
    touches both alike; the ratio is also given per pair of neighbouring runs. ``hyperparams`` (``-params``)
    go over each zoo config."""
    rows = []
    kinds = ("supersuit", "native")
    for algo in algos:
        runs = _alternating_train_runs(algo, repeats, 2, kinds, hyperparams)
        copies = _zoo_hyperparams(algo, hyperparams).get("n_envs", 1)
        for kind in kinds:
            rates = [run[0] for run in runs[kind]]
            total, env = (statistics.median(run[i] for run in runs[kind]) for i in (1, 2))
            rows.append(
                {
                    "benchmark": "train",
                    "path": f"{algo}/{kind}",
                    "copies": copies,
                    "agent_steps_per_s": statistics.median(rates),
                    "repeats": rates,
                    "seconds": total,
                    "env_seconds": env,
                }
            )
            _print_row(rows[-1])
            print(
                f"      of {total:.2f} s per run: env steps {env:.2f} s, "
                f"the learner (acting, buffer, updates) {total - env:.2f} s"
            )
        ss, nat = rows[-2], rows[-1]
        pairs = sorted(n / s for n, s in zip(nat["repeats"], ss["repeats"]))
        nat["speedup_pairs"] = pairs
        learner = nat["seconds"] - nat["env_seconds"]
        print(
            f"  {algo}: native / supersuit {nat['agent_steps_per_s'] / ss['agent_steps_per_s']:.2f}x (per pair of "
            f"neighbouring runs: median {statistics.median(pairs):.2f}x, {pairs[0]:.2f}-{pairs[-1]:.2f}x); with a native "
            f"env that cost nothing at most {ss['seconds'] / learner:.2f}x (Amdahl: the learner's share bounds it)"
        )
    return rows


def run_latency_benchmarks(env_kwargs: dict, seconds: float, repeats: int) -> list[dict]:
    import importlib.util
    import tempfile

    rows = []
    cases = [(u, 20) for u in range(3, 11)] + [(3, g) for g in (30, 40, 50)]
    runtimes = ["sb3"] + (["onnx"] if importlib.util.find_spec("onnxruntime") else [])
    with tempfile.TemporaryDirectory() as tmpdir:
        for n_uavs, grid in cases:
            for runtime in runtimes:
                per = [bench_latency(n_uavs, grid, 300, tmpdir, onnx=runtime == "onnx") for _ in range(repeats)]
                row = {
                    "benchmark": "latency",
                    "runtime": runtime,
                    "n_uavs": n_uavs,
                    "grid": grid,
                    "ms_per_uav": 1e3 * statistics.median(per),
                    "repeats_ms": [1e3 * p for p in per],
                }
                rows.append(row)
                print(
                    f"  {n_uavs:2d} UAVs  {grid}x{grid} grid  {runtime:4s}  {row['ms_per_uav']:.3f} ms per UAV decision",
                    flush=True,
                )
    return rows


def soak(env_kwargs: dict, episodes: int, copies: int = 50, samples: int = 10, seed: int = 0) -> dict[str, Any]:
    """Run ``episodes`` random-policy episodes on the native VecEnv (``copies`` at once) and sample the resident
    memory ``samples`` times along the way: a leak shows as growth from the first sample to the last."""
    from sb3_mets.envs import make_vec_env

    venv = make_vec_env(copies, seed=seed, **env_kwargs)
    rng = np.random.default_rng(seed)
    venv.reset()
    done_episodes, rss, t0 = 0, [], time.perf_counter()
    every = max(episodes // samples, 1)
    next_sample = every
    while done_episodes < episodes:
        _, _, dones, _ = venv.step(rng.integers(0, venv.action_space.n, venv.num_envs))
        done_episodes += int(dones[:: venv.config.n_uavs].sum())
        if done_episodes >= next_sample:
            rss.append(_rss_mb())
            next_sample += every
    venv.close()
    return {
        "benchmark": "soak",
        "path": f"native/{copies}",
        "episodes": done_episodes,
        "seconds": time.perf_counter() - t0,
        "rss_mb": rss,
        "growth_mb": rss[-1] - rss[0],
    }


def run_soak_benchmarks(env_kwargs: dict, seconds: float, repeats: int, episodes: int = 10_000) -> list[dict]:
    row = soak(env_kwargs, episodes)
    print(
        f"  {row['episodes']} episodes in {row['seconds']:.1f} s: resident memory "
        + " ".join(f"{m:.1f}" for m in row["rss_mb"])
        + f" MB (first to last sample: {row['growth_mb']:+.1f} MB)",
        flush=True,
    )
    return [row]


def bench_grid(workers: int, tmpdir: str, jobs: int = 4, budget: int = 6000) -> float:
    """Wall seconds of ``jobs`` equal tiny trainings (mappo, ``budget`` agent-steps) as tasks of a local Ray with
    ``workers`` CPUs."""
    from sb3_mets.experiments.jobs import TrainJob, run_ray

    out = os.path.join(tmpdir, f"grid_{workers}")
    grid = [TrainJob("mappo", seed, budget, out, budget, 1, ("n_envs:2", "n_steps:100")) for seed in range(jobs)]
    t0 = time.perf_counter()
    _, failures = run_ray(grid, "local", report=lambda line: None, local_cpus=workers)  # it imports ray (for a local
    seconds = time.perf_counter() - t0  # head, with the settings that one needs): imported here only after it
    import ray

    ray.shutdown()
    if failures:
        raise RuntimeError("; ".join(failures))
    return seconds


def run_grid_benchmarks(env_kwargs: dict, seconds: float, repeats: int) -> list[dict]:
    import tempfile

    rows = []
    with tempfile.TemporaryDirectory() as tmpdir:
        for workers in (1, 2):
            wall = bench_grid(workers, tmpdir)
            rows.append({"benchmark": "grid", "ray_workers": workers, "trainings": 4, "wall_s": wall})
            print(f"  4 tiny trainings on {workers} local Ray worker(s): {wall:.1f} s", flush=True)
    rows.append({"benchmark": "grid", "speedup": rows[0]["wall_s"] / rows[1]["wall_s"]})
    print(f"  speed-up with 2 workers: {rows[-1]['speedup']:.2f}x", flush=True)
    return rows


def _busy_process() -> subprocess.Popen:
    """Another process that keeps one core busy (a pure-Python loop), as a second job on a shared machine does."""
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def run_busy_benchmarks(env_kwargs: dict, seconds: float, repeats: int, algos=("ets_mappo",)) -> list[dict]:
    """Training agent-steps/s with the default torch threads (``TORCH_THREADS``) and with torch's own default (one
    per core), on a quiet machine and beside one other busy process, in one run: what the default keeps of its
    quiet speed when the machine is shared. Each case: the median of ``repeats`` runs of 2 rollouts."""
    import torch

    cases = {"default": TORCH_THREADS, "torch's default": os.cpu_count() or 1}
    rows = []
    for algo in algos:
        quiet = {}
        for load in ("quiet", "busy"):
            other = _busy_process() if load == "busy" else None
            try:
                for name, threads in cases.items():
                    torch.set_num_threads(threads)
                    rate, rates = bench_train(algo, repeats)
                    quiet.setdefault(name, rate)
                    row = {"benchmark": "busy", "path": f"{algo}/{load}/{name} threads", "threads": threads}
                    rows.append({**row, "agent_steps_per_s": rate, "of_quiet": rate / quiet[name], "repeats": rates})
                    print(
                        f"  {algo}, {load}, {threads} thread(s) ({name}): {rate:,.0f} agent-steps/s, "
                        f"{rate / quiet[name]:.2f} of quiet"
                    )
            finally:
                if other is not None:
                    other.kill()
                    other.wait()
    torch.set_num_threads(TORCH_THREADS)
    return rows


BENCHMARKS = {
    "env": run_env_benchmarks,
    "train": run_train_benchmarks,
    "busy": run_busy_benchmarks,
    "latency": run_latency_benchmarks,
    "soak": run_soak_benchmarks,
    "grid": run_grid_benchmarks,
}
CORES = {"env": 1, "train": 2, "busy": 2, "latency": 1, "soak": 1, "grid": 2}


def build_parser() -> argparse.ArgumentParser:
    from sb3_mets.cli import algo_help

    parser = ArgumentParser(prog="python -m sb3_mets.benchmark", description=__doc__.split("\n")[0])
    parser.add_argument("which", choices=[*BENCHMARKS, "all"], help="what to measure")
    parser.add_argument("--json", default=None, help="also write the figures to this JSON file")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per figure (the median is reported)")
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum length of one timed run")
    parser.add_argument(
        "--cores", type=int, default=None, help="CPU cores to pin to (default: 1 for env and latency, 2 for train)"
    )
    parser.add_argument(
        "--algo", nargs="*", default=None, help=algo_help("train: algorithms to time (default mappo ets_mappo)", False)
    )
    parser.add_argument("--episodes", type=int, default=10_000, help="soak: episodes to run")
    parser.add_argument(
        "--num-threads",
        type=int,
        default=TORCH_THREADS,
        help=f"torch threads (default {TORCH_THREADS}, as train's; 0 or -1: torch's default; busy sets its own)",
    )
    parser.add_argument("--env-kwargs", nargs="*", action=StoreDict, default={}, help="scenario values, key:value")
    parser.add_argument(
        "-params",
        "--hyperparams",
        nargs="+",
        action=StoreDict,
        default={},
        help="train: hyperparameters over each zoo config, key:value (as train's -params), e.g. critic_epochs:2",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes} is invalid; allowed: an integer >= 1.")
    if args.repeats < 1 or args.seconds <= 0 or (args.cores is not None and args.cores < 1):
        parser.error("--repeats and --cores must be >= 1 and --seconds > 0.")
    from sb3_mets.algos import ALGOS

    for algo in args.algo or []:
        if algo not in ALGOS:
            parser.error(f"--algo {algo!r} is unknown; allowed: {', '.join(sorted(ALGOS))}.")
    info = machine_info()
    print(f"machine: {info['cpu_count']} cores ({info['processor']})")
    print("versions: " + ", ".join(f"{k} {v}" for k, v in info.items() if k not in ("cpu_count", "processor")))
    print(f"scenario: METS-v1 {args.env_kwargs or '(defaults)'}; median of {args.repeats} runs\n")
    if args.hyperparams:
        print(f"hyperparameters over the zoo configs: {args.hyperparams}")
    rows: list[dict[str, Any]] = []
    pins = {}
    for name, bench in BENCHMARKS.items():
        if args.which == name or (args.which == "all" and name not in ("grid", "busy")):  # asked by name: grid
            # needs ray, busy loads the machine on purpose
            cores = args.cores or CORES[name]
            pins[name] = _pin(cores)
            threads = set_torch_threads(args.num_threads)
            print(f"[{name}] {pins[name]}, {threads} torch thread(s)")
            if name == "train" and (args.algo or args.hyperparams):
                algos = tuple(args.algo or ("mappo", "ets_mappo"))
                rows += run_train_benchmarks(args.env_kwargs, args.seconds, args.repeats, algos, args.hyperparams)
            elif name == "soak":
                rows += run_soak_benchmarks(args.env_kwargs, args.seconds, args.repeats, args.episodes)
            else:
                rows += bench(args.env_kwargs, args.seconds, args.repeats)
    pinned = pins
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": info, "pinned": pinned, "env_kwargs": args.env_kwargs, "results": rows}, f, indent=2)
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
