"""The training benchmarks (``python -m sb3_mets.benchmark train|busy``): agent-steps per second of ``learn()``
with each zoo config, on each VecEnv kind, and on a quiet and a busy machine."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from typing import Any

from sb3_mets.benchmarks.env import print_row
from sb3_mets.runs.folders.values import parse_policy_kwargs
from sb3_mets.runs.threads import TORCH_THREADS

__all__ = ["bench_train", "run_train_benchmarks", "run_busy_benchmarks"]


def _zoo_hyperparams(algo: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The algorithm's METS-v1 zoo config, ``overrides`` (``-params``) over it, as ``train`` reads them."""
    from sb3_mets.runs.folders.files import default_config_path, read_zoo_entry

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
    if hp.get("imitation_timesteps"):  # ego_mappo's warm start runs once before training: its cost is not a rate
        hp["imitation_timesteps"] = 0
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
        if (_zoo_hyperparams(algo, hyperparams).get("env_kwargs") or {}).get("scenario_ranges") is not None:
            rows += _scenario_ranges_rows(algo, repeats, hyperparams)
            continue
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
            print_row(rows[-1])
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
    by_path = {row["path"]: row["agent_steps_per_s"] for row in rows}
    masked = by_path.get("stee_mappo_masked/native")
    for path, rate in by_path.items():
        if masked and path.endswith("/native/default scenario"):
            print(f"  {path.split('/')[0]} on the default scenario / stee_mappo_masked: {rate / masked:.2f}x")
    return rows


def _scenario_ranges_rows(algo: str, repeats: int, hyperparams: dict | None) -> list[dict]:
    """A learner trained over scenario ranges (the native VecEnv only: the SuperSuit path draws none), timed on
    its config's ranges and on the default scenario (ranges off), runs alternating."""
    config = _zoo_hyperparams(algo, hyperparams)
    default = {**(hyperparams or {}), "env_kwargs": {**config["env_kwargs"], "scenario_ranges": None}}
    settings = {"ranges": hyperparams, "default scenario": default}
    runs: dict[str, list] = {name: [] for name in settings}
    for r in range(repeats + 1):
        for name, hp in settings.items():
            run = _train_run(algo, r, 2, "native", hp)
            if r:
                runs[name].append(run)
    rows = []
    for name in settings:
        rates = [run[0] for run in runs[name]]
        total, env = (statistics.median(run[i] for run in runs[name]) for i in (1, 2))
        row = {
            "benchmark": "train",
            "path": f"{algo}/native/{name}",
            "copies": config.get("n_envs", 1),
            "agent_steps_per_s": statistics.median(rates),
            "repeats": rates,
            "seconds": total,
            "env_seconds": env,
        }
        rows.append(row)
        print_row(row)
        learner = total - env
        print(f"      of {total:.2f} s per run: env steps {env:.2f} s, the learner (acting, buffer, updates) {learner:.2f} s")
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
