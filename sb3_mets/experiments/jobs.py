"""The protocol's units of work: trainings (one subprocess each, resumable) and evaluations (cached JSON)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from sb3_mets.common.records.io import append_json, write_json
from sb3_mets.runs.threads import TORCH_THREADS

__all__ = ["TrainJob", "EvalJob", "Interrupted", "run_local", "run_ray", "run_jobs"]

ENV_ID = "METS-v1"


class Interrupted(RuntimeError):
    """The protocol was stopped (Ctrl-C, SIGTERM): the trainings under way saved their models, none was started."""


#: set when the protocol is stopped: no training starts after it
_STOP = threading.Event()
#: the trainings under way (each in its own session, so that a signal reaches them once, from :func:`run_local`)
_RUNNING: set[subprocess.Popen] = set()
_RUNNING_LOCK = threading.Lock()


@dataclass(frozen=True)
class TrainJob:
    """``python -m sb3_mets.train`` for one algorithm and seed, into ``out/runs/seed_S/ALGO/METS-v1_1``.

    A finished training leaves ``done.json`` in its run folder and is reused. An interrupted one (Ctrl-C or
    SIGTERM: ``sb3_mets.train`` saves its model and exits 130) is resumed with ``--resume``, from its timestep
    count, by the next run of the protocol; one that crashed without a model is trained again from the start.
    Each attempt's wall time is kept in ``attempts.json``; ``done.json`` gives their sum.

    An off-policy learner also saves its replay when it is stopped (``--save-replay-buffer``), so that a resumed
    training samples what it had collected; a finished training's replay is deleted (it is large, and the
    model is what the protocol keeps). A training resumed on another machine, without the replay file, starts
    with an empty replay and goes on learning from what it collects.
    """

    algo: str
    seed: int
    budget: int
    out: str
    eval_freq: int
    eval_episodes: int = 5
    params: tuple[str, ...] = ()
    threads: int = TORCH_THREADS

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

    @property
    def zoo_run_dir(self) -> str:
        """``out/ALGO/METS-v1_S``: a link to :attr:`run_dir`, so that ``out`` is also an RL Zoo log folder
        (``logs/ALGO/ENV_N``, one run per seed) that ``enjoy -f out``, ``evaluate -f out`` and ``rl_zoo3.plots``
        read as they read ``logs/``."""
        return os.path.join(self.out, self.algo, f"{ENV_ID}_{self.seed}")

    def link_zoo_run(self) -> None:
        """Make :attr:`zoo_run_dir` point at :attr:`run_dir` (a relative link; nothing where links cannot be made)."""
        link = self.zoo_run_dir
        os.makedirs(os.path.dirname(link), exist_ok=True)
        target = os.path.relpath(self.run_dir, os.path.dirname(link))
        if os.path.islink(link):
            if os.readlink(link) == target:
                return
            os.unlink(link)
        elif os.path.isdir(link):  # a copy of the tree made without links: its run may be stale
            shutil.rmtree(link)
        with contextlib.suppress(OSError):
            os.symlink(target, link, target_is_directory=True)

    def is_done(self) -> bool:
        return os.path.isfile(os.path.join(self.run_dir, "done.json")) and os.path.isfile(self.model_path)

    def trained_budget(self) -> int | None:
        """The agent-steps a finished training was started with (its ``done.json`` command's ``-n``)."""
        with open(os.path.join(self.run_dir, "done.json")) as f:
            command = json.load(f)["command"]
        return int(command[command.index("-n") + 1]) if "-n" in command else None

    def is_done_at_budget(self) -> bool:
        """Finished, and trained with this job's budget (a finished run of another budget is not this job's)."""
        return self.is_done() and self.trained_budget() == self.budget

    def is_resumable(self) -> bool:
        """An unfinished training that saved its model and its run's flags (what ``--resume`` continues)."""
        return os.path.isfile(self.model_path) and os.path.isfile(os.path.join(self.run_dir, ENV_ID, "args.yml"))

    def resume_command(self) -> list[str]:
        return [sys.executable, "-m", "sb3_mets.train", "--resume", self.run_dir]

    def command(self) -> list[str]:
        cmd = [sys.executable, "-m", "sb3_mets.train", "--algo", self.algo, "--env", ENV_ID, "-n", str(self.budget)]
        cmd += ["--seed", str(self.seed), "-f", self.folder, "--eval-freq", str(self.eval_freq)]
        cmd += ["--eval-episodes", str(self.eval_episodes), "--num-threads", str(self.threads)]
        if self.off_policy:
            cmd.append("--save-replay-buffer")
        if self.params:
            cmd += ["-params", *self.params]
        return cmd

    @property
    def off_policy(self) -> bool:
        """Whether the algorithm learns from a replay (which a stopped training then saves beside its model)."""
        from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

        from sb3_mets.algos import ALGOS

        return issubclass(ALGOS.get(self.algo, object), OffPolicyAlgorithm)  # a planner is no algorithm

    @property
    def replay_path(self) -> str:
        return os.path.join(self.run_dir, "replay_buffer.pkl")

    def run(self) -> dict[str, Any]:
        """Train (unless done), or resume an interrupted training; returns {"job", "reused", "seconds"} (seconds:
        this attempt's). Raises :class:`Interrupted` when the protocol was stopped, RuntimeError naming the log
        when the training failed."""
        if self.is_done():
            trained = self.trained_budget()
            if trained is not None and trained != self.budget:  # never reuse, nor overwrite, another budget's model
                raise RuntimeError(
                    f"{self.name}: the finished run in {self.run_dir} trained {trained} agent-steps, not the "
                    f"{self.budget} asked; allowed: --budget {trained}, or move that run folder away to train again"
                )
            self.link_zoo_run()
            return {"job": self.name, "reused": True, "seconds": 0.0}
        if _STOP.is_set():
            raise Interrupted(f"{self.name}: not started, the protocol was stopped")
        resume = self.is_resumable()
        if not resume:
            shutil.rmtree(os.path.join(self.folder, self.algo), ignore_errors=True)  # a crashed attempt
        os.makedirs(self.folder, exist_ok=True)
        t0 = time.time()
        with open(self.log_path, "a" if resume else "w") as log:
            code = _run_training(self.resume_command() if resume else self.command(), log, _child_env(self.threads))
        seconds = time.time() - t0
        attempts = self._record_attempt(seconds, code, resume)
        if code == 130:  # stopped (Ctrl-C, SIGTERM): what it saved is resumed by the next run
            saved = "its model saved" if os.path.isfile(self.model_path) else "nothing saved yet"
            raise Interrupted(f"{self.name}: interrupted after {seconds:.0f} s, {saved}; run again to go on")
        if code != 0 or not os.path.isfile(self.model_path):
            raise RuntimeError(f"training {self.name} failed (exit {code}); see {self.log_path}")
        total = sum(a["seconds"] for a in attempts)
        with contextlib.suppress(FileNotFoundError):
            os.remove(self.replay_path)
        write_json(os.path.join(self.run_dir, "done.json"), {"command": self.command()[1:], "seconds": total})
        self.link_zoo_run()
        return {"job": self.name, "reused": False, "seconds": seconds}

    def _record_attempt(self, seconds: float, code: int, resumed: bool) -> list[dict[str, Any]]:
        """Append this attempt to ``attempts.json`` in the run folder (when the training made one); returns them all."""
        attempt = {"seconds": seconds, "exit": code, "resumed": resumed}
        if not os.path.isdir(self.run_dir):
            return [attempt]
        return append_json(os.path.join(self.run_dir, "attempts.json"), attempt, fresh=not resumed)

    @property
    def name(self) -> str:
        return f"{self.algo} seed {self.seed}"


def _run_training(cmd: list[str], log, env: dict[str, str]) -> int:
    """Run one training to its end, as one of :data:`_RUNNING`; its exit status."""
    with _RUNNING_LOCK:
        if _STOP.is_set():
            return 130
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        _RUNNING.add(proc)
    try:
        return proc.wait()
    finally:
        with _RUNNING_LOCK:
            _RUNNING.discard(proc)


def _stop_trainings(signum, frame) -> None:
    """Ctrl-C or SIGTERM during the protocol: start no more trainings and stop those under way, once each (each
    saves its model: the next run of the protocol resumes it)."""
    with _RUNNING_LOCK:
        first = not _STOP.is_set()
        _STOP.set()
        running = list(_RUNNING)
    if first:
        print("\nstopping: the trainings under way save their models; run the same command again to resume", flush=True)
        for proc in running:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)


def _child_env(threads: int) -> dict[str, str]:
    env = dict(os.environ)
    for key in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[key] = str(threads)
    return env


#: the protocols' test layouts (docs/environment.md, "Protocol"): 20 episodes, seeds 1000-1019
TEST_EPISODES, TEST_SEED = 20, 1000


@dataclass(frozen=True)
class EvalJob:
    """Fly a trained model (or a planner) over ``episodes`` episodes of a scenario; cached as JSON, its file named
    for the scenario (and for its layouts where they are not the test layouts)."""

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
        what = "".join(f"_{k}{_file_value(v)}" for k, v in self.scenario) or "_default"
        return os.path.join(self.out, "eval", who + what + layouts_suffix(self.episodes, self.eval_seed))

    def run(self) -> dict[str, Any]:
        """The evaluation's JSON (computed once; a later run reads the cached file)."""
        from sb3_mets.runs.evaluation.flights import fly
        from sb3_mets.runs.evaluation.policies import load_policy
        from sb3_mets.runs.evaluation.stats import write_evaluation

        path = self.prefix + ".json"
        digest = file_sha256(self.model_path) if self.model_path else None
        if os.path.isfile(path):
            with open(path) as f:
                cached = json.load(f)
            same_layouts = (cached.get("episodes"), cached.get("seed")) == (self.episodes, self.eval_seed)
            if cached.get("model_sha256") == digest and same_layouts:  # a retrained model is evaluated again
                return cached
        policy, env_kwargs = load_policy(self.algo, self.model_path, dict(self.scenario), seed=self.eval_seed)
        results = fly(policy, env_kwargs, self.episodes, self.eval_seed)
        meta = {"algo": self.algo, "train_seed": self.seed, "model": self.model_path, "model_sha256": digest}
        meta["scenario"] = dict(self.scenario)
        meta.update(env_kwargs=env_kwargs, episodes=self.episodes, seed=self.eval_seed, deterministic=True)
        write_evaluation(self.prefix, results, meta)
        with open(path) as f:
            return json.load(f)


def layouts_suffix(episodes: int, eval_seed: int) -> str:
    """What a file of ``episodes`` layouts from ``eval_seed`` adds to its name: nothing for the test layouts, so that
    other layouts are kept beside them, never in their place."""
    return "" if (episodes, eval_seed) == (TEST_EPISODES, TEST_SEED) else f"_{episodes}episodes_from{eval_seed}"


def _file_value(value: Any) -> str:
    """A scenario value in a file name: ``30x30`` for a grid size."""
    return "x".join(map(str, value)) if isinstance(value, (list, tuple)) else str(value)


def file_sha256(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def run_local(jobs: Iterable, workers: int, report: Callable[[str], None] = print) -> tuple[list, list[str]]:
    """Run ``job.run()`` for every job on ``workers`` threads (trainings are subprocesses, so threads suffice);
    returns (results, failure messages). Ctrl-C or SIGTERM stops it (:func:`_stop_trainings`): the trainings under
    way save their models, no other starts, and :class:`Interrupted` is raised when they have."""
    jobs = list(jobs)
    results, failures = [], []

    def one(job):
        try:
            out = job.run()
            _report_done(job, out, report)
            return out
        except Interrupted:
            return None
        except Exception as err:  # noqa: BLE001 - a failed job is reported, the others go on
            failures.append(f"{getattr(job, 'name', job)}: {err}")
            report(f"  FAILED: {failures[-1]}")
            return None

    handlers = {}
    if threading.current_thread() is threading.main_thread():
        handlers = {sig: signal.signal(sig, _stop_trainings) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
            results = list(pool.map(one, jobs))
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    if _STOP.is_set():
        _STOP.clear()
        raise Interrupted("the protocol was stopped; its finished and interrupted trainings are kept: run it again to go on")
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
    if address == "local":  # a head on this machine that only this process uses: Ray's token authentication
        # fails to start it here (AuthenticationError: the client has no token), so it is off unless asked for
        # (read when ray is imported)
        os.environ.setdefault("RAY_AUTH_MODE", "disabled")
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
