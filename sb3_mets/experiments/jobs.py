"""The protocol's units of work: trainings (one subprocess each, resumable) and evaluations (cached JSON)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from sb3_mets.common.io import write_json

__all__ = ["TrainJob", "EvalJob", "run_local", "run_ray", "run_jobs"]

ENV_ID = "METS-v1"


@dataclass(frozen=True)
class TrainJob:
    """``python -m sb3_mets.train`` for one algorithm and seed, into ``out/runs/seed_S/ALGO/METS-v1_1``.

    A finished training leaves ``done.json`` in its run folder and is reused; an unfinished one (no
    ``done.json``: interrupted, crashed) is removed and trained again from the start.
    """

    algo: str
    seed: int
    budget: int
    out: str
    eval_freq: int
    eval_episodes: int = 5
    params: tuple[str, ...] = ()
    threads: int = 1

    @property
    def folder(self) -> str:
        return os.path.join(self.out, "runs", f"seed_{self.seed}")

    @property
    def run_dir(self) -> str:
        return os.path.join(self.folder, self.algo, f"{ENV_ID}_1")

    @property
    def model_path(self) -> str:
        return os.path.join(self.run_dir, f"{ENV_ID}.zip")

    @property
    def log_path(self) -> str:
        return os.path.join(self.folder, f"{self.algo}.log")

    def is_done(self) -> bool:
        return os.path.isfile(os.path.join(self.run_dir, "done.json")) and os.path.isfile(self.model_path)

    def command(self) -> list[str]:
        cmd = [sys.executable, "-m", "sb3_mets.train", "--algo", self.algo, "--env", ENV_ID, "-n", str(self.budget)]
        cmd += ["--seed", str(self.seed), "-f", self.folder, "--eval-freq", str(self.eval_freq)]
        cmd += ["--eval-episodes", str(self.eval_episodes), "--num-threads", str(self.threads)]
        if self.params:
            cmd += ["-params", *self.params]
        return cmd

    def run(self) -> dict[str, Any]:
        """Train (unless done); returns {"job", "reused", "seconds"}; raises RuntimeError naming the log on failure."""
        if self.is_done():
            return {"job": self.name, "reused": True, "seconds": 0.0}
        shutil.rmtree(os.path.join(self.folder, self.algo), ignore_errors=True)  # an unfinished attempt
        os.makedirs(self.folder, exist_ok=True)
        t0 = time.time()
        with open(self.log_path, "w") as log:
            proc = subprocess.run(self.command(), stdout=log, stderr=subprocess.STDOUT, env=_child_env(self.threads))
        if proc.returncode != 0 or not os.path.isfile(self.model_path):
            raise RuntimeError(f"training {self.name} failed (exit {proc.returncode}); see {self.log_path}")
        seconds = time.time() - t0
        write_json(os.path.join(self.run_dir, "done.json"), {"command": self.command()[1:], "seconds": seconds})
        return {"job": self.name, "reused": False, "seconds": seconds}

    @property
    def name(self) -> str:
        return f"{self.algo} seed {self.seed}"


def _child_env(threads: int) -> dict[str, str]:
    env = dict(os.environ)
    for key in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[key] = str(threads)
    return env


@dataclass(frozen=True)
class EvalJob:
    """Fly a trained model (or a planner) over ``episodes`` episodes of a scenario; cached as JSON."""

    algo: str
    model_path: str | None  # None for a planner
    seed: int | None  # training seed (None for a planner)
    scenario: tuple[tuple[str, Any], ...]  # env values changed for a generalization test
    episodes: int
    eval_seed: int
    out: str
    tag: str = field(default="")

    @property
    def name(self) -> str:
        return f"evaluation of {self.algo}" + ("" if self.seed is None else f" seed {self.seed}") + f" {dict(self.scenario)}"

    @property
    def prefix(self) -> str:
        who = self.algo if self.seed is None else f"{self.algo}_seed{self.seed}"
        what = "".join(f"_{k}{v}" for k, v in self.scenario) or "_default"
        return os.path.join(self.out, "eval", who + what)

    def run(self) -> dict[str, Any]:
        """The evaluation's JSON (computed once; a later run reads the cached file)."""
        import json

        from sb3_mets.common.runs import fly, load_policy, write_evaluation

        path = self.prefix + ".json"
        digest = _sha256(self.model_path) if self.model_path else None
        if os.path.isfile(path):
            with open(path) as f:
                cached = json.load(f)
            if cached.get("model_sha256") == digest:  # the same model: reuse (a retrained one is evaluated again)
                return cached
        policy, env_kwargs = load_policy(self.algo, self.model_path, dict(self.scenario), seed=self.eval_seed)
        results = fly(policy, env_kwargs, self.episodes, self.eval_seed)
        meta = {"algo": self.algo, "train_seed": self.seed, "model": self.model_path, "model_sha256": digest}
        meta["scenario"] = dict(self.scenario)
        meta.update(env_kwargs=env_kwargs, episodes=self.episodes, seed=self.eval_seed, deterministic=True)
        write_evaluation(self.prefix, results, meta)
        with open(path) as f:
            return json.load(f)


def _sha256(path: str) -> str:
    import hashlib

    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def run_local(jobs: Iterable, workers: int, report: Callable[[str], None] = print) -> tuple[list, list[str]]:
    """Run ``job.run()`` for every job on ``workers`` threads (trainings are subprocesses, so threads suffice);
    returns (results, failure messages)."""
    jobs = list(jobs)
    results, failures = [], []

    def one(job):
        try:
            out = job.run()
            _report_done(job, out, report)
            return out
        except Exception as err:  # noqa: BLE001 - a failed job is reported, the others go on
            failures.append(f"{getattr(job, 'name', job)}: {err}")
            report(f"  FAILED: {failures[-1]}")
            return None

    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        results = list(pool.map(one, jobs))
    return results, failures


def run_ray(
    jobs: Iterable,
    address: str,
    report: Callable[[str], None] = print,
    cpus: float = 1.0,
    gpus: float = 0.0,
    retries: int = 2,
    local_cpus: int | None = None,
) -> tuple[list, list[str]]:
    """Run ``job.run()`` for every job as a Ray task needing ``cpus`` CPUs (and ``gpus`` GPUs) on the cluster at
    ``address`` ("auto", "HOST:PORT", or "local" for a Ray started here). A task whose worker dies, or whose
    training fails (a killed subprocess, an error), is retried up to ``retries`` times; what still fails is
    reported, and the others go on. Every job writes into the output folder, which the cluster's machines
    must share (docs/scaling.md); a job already done there (a resumed grid) returns at once. ``local_cpus``:
    the CPUs of a "local" Ray (default: the machine's)."""
    import ray

    jobs = list(jobs)
    if not ray.is_initialized():
        ray.init(
            address=None if address == "local" else address,
            num_cpus=local_cpus if address == "local" else None,
            include_dashboard=False,
            log_to_driver=False,
            ignore_reinit_error=True,
            runtime_env={"env_vars": {"OMP_NUM_THREADS": str(max(int(cpus), 1))}},
        )
    task = ray.remote(num_cpus=cpus, num_gpus=gpus, max_retries=retries, retry_exceptions=True)(_run_job)
    refs = [task.options(name=getattr(job, "name", "job")).remote(job) for job in jobs]
    results, failures = [], []
    for job, ref in zip(jobs, refs):
        try:
            out = ray.get(ref)
            results.append(out)
            _report_done(job, out, report, ", on Ray")
        except Exception as err:  # noqa: BLE001 - a failed job is reported, the others go on
            results.append(None)
            failures.append(f"{getattr(job, 'name', job)}: {err}")
            report(f"  FAILED (after {retries} retries): {failures[-1]}")
    return results, failures


def _report_done(job, out: dict, report: Callable[[str], None], where: str = "") -> None:
    if isinstance(job, TrainJob):
        report(f"  {'reused' if out['reused'] else 'trained'}: {job.name} ({out['seconds']:.0f} s{where})")


def _run_job(job):
    return job.run()


def run_jobs(
    jobs: Iterable, workers: int = 1, ray_address: str | None = None, report: Callable[[str], None] = print, **ray_kw
):
    """Run jobs locally (``workers`` at once) or, with ``ray_address``, as Ray tasks."""
    if ray_address:
        return run_ray(jobs, ray_address, report, **ray_kw)
    return run_local(jobs, workers, report)
